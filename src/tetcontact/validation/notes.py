"""The fixed prose of validation.md: the frictionless formulation and the Hertz set-up.

``tetcontact.validation.render`` writes these paragraphs between the measured tables.
"""

__all__ = ["FORMULATION_NOTES", "HERTZ_NOTES", "RIGID_NOTE"]

#: where the rigid bodies that move or carry a load are validated (by the tests)
RIGID_NOTE = ("A rigid body that moves or carries a load (motion equivalence, force control, "
              "a turned roller with friction): [validation_rigid.md](validation_rigid.md), "
              "measured by tests/stepping/test_rigid_motion.py; the turned roller also "
              "below, in \"Any bodies, any pairs\".\n")

FORMULATION_NOTES = """## The frictionless formulation in brief

`run.formulation = "frictionless"` (tetcontact.stepping.frictionless): small-strain total
displacements from the initial configuration, K assembled once; driven DOFs get t v.
Signorini conditions at every source surface node without a driven DOF (corner and
mid-edge nodes for tet10) by a primal-dual active set (deal.II step-41/42): active nodes
are held on the tangent plane of the target at their closest point p with normal n
(n . u = n . (p - X)), tangential motion free; nodes that penetrate (gap < -1e-6 h) are
added, nodes whose normal reaction pulls (negative) are released, p and n are re-projected
each iteration; converged when the set is unchanged, nothing penetrates and the active
nodes lie on the target. A node that changes state 8 times within a step is kept active
for the rest of the step (ping-pong guard; counted in `frozen`); no convergence within
`run.max_active_set_iterations` is a RunFailure naming the step, the penetrating and
pulling node counts.

*Normal-only constraints by nodal rotation, not multipliers*: the three DOFs of each
active node are rotated into (n, t1, t2); K' = R^T K R is still symmetric positive
definite and the normal DOF is an ordinary Dirichlet DOF, so every backend (AMG, CHOLMOD,
PARDISO, SuperLU) applies unchanged and the normal reaction is the nodal contact force.
A multiplier (saddle-point) system would lose definiteness and the AMG/CG and Cholesky
paths. The AMG near-null space is rotated with the DOFs (R^T B); the hierarchy is
rebuilt at the start of each step, so a resumed run repeats the same arithmetic.

*Pressure*: nodal normal force over its tributary area A_i = integral of N_i over the
source surface, each face weighted by max(0, -n_face . n) (area facing the target). For
tet10 the corner shape functions of a tri6 integrate to zero (a uniform pressure loads
only mid-edge nodes) and a smooth positive pressure gives corners small forces of either
sign; so for the `contact_pressure` output corners take the mean pressure of their
neighbouring mid-edge nodes. The release test uses the raw nodal reaction (the
multiplier of the discrete Signorini problem): with K SPD the discrete problem has one
solution, so the converged state does not depend on the path to it (pressing to 1 mm in
one step or through 0.25 and 0.5 mm gives the same force to all digits; releasing by the
recovered pressure instead gave 550 N vs 560 N). In that solution a few tet10 corner
nodes inside the contact zone are released at gaps of a few micrometres (their
consistent load would pull), so for tet10 the contact area counts the surface triangles
whose three mid-edge nodes are active. The total contact force is the sum of the nodal
reactions.
"""


HERTZ_NOTES = """Deformable hemisphere R = 50 mm (pole at the origin), flat face driven by -d in z
only (plus three pins as in the patch test: node nearest the flat-face centre in x and y,
node nearest (R/2, 0) in y), pressed onto a rigid plane (R_eff = 50 mm) and onto a rigid
sphere R = 50 mm (R_eff = 25 mm). Gmsh refinement around the pole: tet10 2 mm within
14 mm (15 mm elsewhere); tet4 0.7 mm within 20 mm (5 mm elsewhere: linear tets are too
stiff with coarse bulk elements, the bulk compliance matters at the 1 % level). The
rigid sphere is refined to 0.6 mm facets within 10 mm of its contact point: a chord s on
radius R lies s^2/(8R) inside the sphere, 22 um for 3 mm facets (2 % of d = 1 mm, a
biased gap), 0.9 um for 0.6 mm.

**What Hertz assumes.** Two elastic half-spaces touching over a circle a << R, the
profile near the contact a paraboloid, frictionless; d is the *approach of points far
from the contact* (at infinite depth). Then a^2 = R d, F = (4/3) E* sqrt(R) d^1.5 and
p = p0 sqrt(1 - r^2/a^2).

**Why the hemisphere differs.** Our d is imposed on the flat face, only R = 50 mm from
the contact. A half-space would keep deforming below that depth; the hemisphere's flat
face is held, so that far-field compliance is missing and the body is stiffer: the raw
force is 4-12 % above Hertz at d = 1 mm (the column *raw err*, kept in the table) on
every mesh, and it grows with a/R. Refining the mesh does not remove it (convergence
below): it is geometry, not discretization.

**The correction.** Split the approach into the local Hertz part and the body's far
field: d = d_H(F) - c F, d_H(F) = (3F/(4 E* sqrt R))^(2/3) the half-space approach, c
[m/N] the compliance the half-space has and the hemisphere lacks. c is measured *without
contact*: the Hertz pressure of approach d is applied as a traction on the hemisphere
(flat face held in z as in the contact runs), one linear solve gives the pole
displacement u_pole towards the target, and c = (a^2/R - u_pole)/F (a^2/R = d_H is the
half-space pole displacement of that same load). F_ref solves d = d_H(F) - c F
(bisection, below the maximum of the right side; nan if there is no root).

**Why it is not circular.** c comes from a different problem (a prescribed traction, no
contact, no active set) on a different and finer mesh: tet10 with 1.5 mm near the pole,
finer than every contact mesh; the contact runs do not touch it. Its convergence over
three tet10 meshes is tabulated below (the force change from the 2 mm to the 1.5 mm mesh
bounds its own error; the contact runs use 2 mm too, but a different problem), and the Boussinesq value of the half-space compliance below depth
R is shown as an order-of-magnitude check. The correction is 3-4 % of the force at
d = 1 mm at nu = 0.3 and 0.49; the test suite also asserts it stays between 0 and 12 %.

**Coupling of normal and tangential displacements.** With the body correction alone the
FE force was still 3-4 % high at nu = 0.3 and within 1 % at nu = 0.49, the gap growing
with d: Hertz's half-space theory decouples normal and tangential surface displacements,
and on curved surfaces they couple at first order in a/R for compressible material. Two
terms, both in the FE model (`tetcontact.validation.hertz.coupling_factor`):
(1) the Hertz pressure moves surface points inwards by
u_r = -(1-2nu)(1+nu)/(3E) (a^2/r) p0 [1 - (1 - r^2/a^2)^1.5] (Johnson 3.41b), and sliding
along surface slopes r/R_s and r/R_t closes the gap by -u_r r/R = K [1 - (1 - r^2/a^2)^1.5];
(2) the contact force acts along the target normal, tilted by r/R from the source surface
normal, i.e. an outward radial shear p r/R on the source, which moves the surface inside
radius r towards the target by (1-2nu)(1+nu)/E int_r^a q ds = K (1 - r^2/a^2)^1.5
(Cerruti's point-force solution integrated over the circle). Together a *uniform* closure
K = (1-2nu)(1+nu) p0 a^2/(3ER) over the contact: the profile is unchanged and the approach
grows from d to d + K, F/F_Hertz = (1 + k)^1.5 with k = 2(1-2nu) a/(3 pi (1-nu) R):
+2.6 % on the plane and +3.7 % on the sphere at nu = 0.3 and d = 1 mm, +0.2 % at
nu = 0.49, zero at nu = 0.5. The tests integrate both closures numerically (Johnson's u_r
and Cerruti's kernel by quadrature over the contact circle) and find the sum uniform and
equal to K to 0.5 %. The reference of the acceptance, F_ref, solves d = d_l - c F with
F = F_Hertz(d_l) (1 + k(d_l))^1.5; the tables keep the raw Hertz and the Hertz + body
errors beside it, and the Poisson's-ratio sweep below checks the nu dependence.

**Checks that need no correction.** The relations between the contact radius and the
force or the peak pressure, F = 4 E* a^3/(3R) and p0 = 2 E* a/(pi R) = 3F/(2 pi a^2),
are local: the far field adds an almost uniform rigid shift over the contact circle
(a << R), which changes d but not the pressure needed to flatten the paraboloid over a
circle of radius a. So F against a does not depend on the truncation (nor on the
coupling, which is a uniform shift too). a_fit and p0_fit
come from fitting p0 sqrt(1 - r^2/a^2) to the nodal pressures; F depends on a^3, so this
check needs several elements across the contact to be sharp.

**Active-set acceptance on a faceted target.** The stepper accepts a set when nothing
changes, nothing penetrates (gap >= -1e-6 h) and the active nodes lie on the target
(|gap| <= 1e-6 h, or their closest-point planes stopped moving). A relaxed criterion
remains in the code: after 10 iterations a positive active-node gap below 1e-4 h is
accepted (a node near a facet edge of a coarse faceted sphere can alternate between the
two facet planes). With the target refined to 0.6 mm facets it is not used: the column
*relaxed* counts the solves it accepted, and the ping-pong guard's frozen nodes are in
*frozen* (the stepper's `frozen` / `frozen_total` and `relaxed` / `relaxed_total`).
"""
