"""Two-body problems for the mortar tests: stacked blocks meshed independently (the
builders live in the validation module, which ``tetcontact validate`` runs too)."""

from tetcontact.validation.mortar import block_mesh, holding, stacked_blocks

__all__ = ["block_mesh", "holding", "stacked_blocks"]
