# tetcontact: `make demo` runs the paper's two-balls example, `make test` the test suite.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: demo test test-all test-mpi mpi peers validate bench bench-smoke bench-peers lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $@

demo: $(VENV)/.installed
	$(BIN)/tetcontact run examples/two_balls.toml -o results/two_balls --overwrite

# The tests run hermetic: a new, empty mesh cache, Numba kernel cache and Matplotlib cache
# of their own (removed afterwards), so that no result depends on what a cache holds.
HERMETIC = tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && \
  export TETCONTACT_CACHE=$$tmp/meshes NUMBA_CACHE_DIR=$$tmp/numba MPLCONFIGDIR=$$tmp/mpl &&

test: $(VENV)/.installed
	@$(HERMETIC) $(BIN)/python -m pytest

test-all: $(VENV)/.installed
	@$(HERMETIC) $(BIN)/python -m pytest -m ''

# distributed runs (docs/scaling.md): Debian's PETSc 3.18 (with Open MPI), then mpi4py and
# petsc4py built against it in the venv (PyPI has no petsc4py wheel for CPython 3.11);
# each part is skipped when already there
PETSC_DIR ?= /usr/lib/petscdir/petsc3.18/x86_64-linux-gnu-real
SUDO      ?= $(shell [ "$$(id -u)" = 0 ] || echo sudo)
MPIRUN_ENV := OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1

mpi: $(VENV)/.installed
	@if [ ! -f $(PETSC_DIR)/include/petsc.h ] || ! command -v mpirun >/dev/null; then \
	  $(SUDO) apt-get update -q && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y \
	    -q --no-install-recommends libpetsc-real3.18-dev libopenblas0-pthread; fi
	@if ! $(BIN)/python -c 'import mpi4py, petsc4py, pymetis' 2>/dev/null; then \
	  $(BIN)/python -m pip install -q setuptools wheel 'mpi4py>=3.1' 'pymetis>=2023.1' && \
	  PETSC_DIR=$(PETSC_DIR) $(BIN)/python -m pip install -q --no-build-isolation \
	    petsc4py==3.18.5; fi
	@$(BIN)/python -c 'from petsc4py import PETSc; from mpi4py import MPI; \
	  print("petsc4py", PETSc.Sys.getVersion(), "mpi4py", MPI.Get_library_version().split(",")[0])'

# the MPI tests: pytest on one process; each test launches `mpirun -n 2` (tests/mpi)
test-mpi: $(VENV)/.installed
	@$(HERMETIC) $(MPIRUN_ENV) $(BIN)/python -m pytest -m '' tests/mpi tests/solve/test_petsc.py

# peer codes for `benchmarks/run.py --peers` (docs/performance.md, "Peers"): Debian's
# CalculiX (ccx) and the Kratos wheels in a venv of their own (KRATOS_PYTHON: CPython 3.11,
# the wheels' ABI), kept apart from .venv so that neither's pins touch the other;
# each part is skipped when already there
PEERS_VENV    := .venv-peers
KRATOS_PYTHON ?= python3.11
KRATOS_PKGS   := KratosMultiphysics==10.4.* KratosStructuralMechanicsApplication==10.4.* \
                 KratosContactStructuralMechanicsApplication==10.4.*

peers:
	@if ! command -v ccx >/dev/null; then \
	  $(SUDO) apt-get update -q && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y \
	    -q --no-install-recommends calculix-ccx; fi
	@if ! $(PEERS_VENV)/bin/python -c 'import KratosMultiphysics.ContactStructuralMechanicsApplication' \
	    >/dev/null 2>&1; then \
	  [ -x $(PEERS_VENV)/bin/python ] || $(KRATOS_PYTHON) -m venv $(PEERS_VENV); \
	  $(PEERS_VENV)/bin/python -m pip install -q --upgrade pip && \
	  $(PEERS_VENV)/bin/python -m pip install -q $(KRATOS_PKGS); fi
	@printf 'ccx %s\n' "$$(command -v ccx)"
	@$(PEERS_VENV)/bin/python -c 'import importlib.metadata as m; \
	  print("Kratos", m.version("KratosMultiphysics"), "python", __import__("sys").version.split()[0])'

validate: $(VENV)/.installed
	$(BIN)/tetcontact validate -o docs --overwrite

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/run.py

bench-smoke: $(VENV)/.installed
	$(BIN)/python benchmarks/run.py --smoke --out $${TMPDIR:-/tmp}/tetcontact-bench-smoke.json

# tetcontact and its peers on the same meshes (make peers first; a missing peer is skipped)
bench-peers: $(VENV)/.installed
	$(BIN)/python benchmarks/run.py --peers

lint: $(VENV)/.installed
	$(BIN)/python -m pip install -q ruff
	$(BIN)/ruff check src tests benchmarks

clean:
	rm -rf $(VENV) $(PEERS_VENV) results build src/*.egg-info
