"""The one tolerance table of the test suite (kornia's convention), plus geometric tolerances with reasons."""

#: dtype -> (rtol, atol) for comparing computed arrays.
DTYPE_TOL = {"float32": (1e-4, 1e-5), "float64": (1e-9, 1e-12)}

#: Spec parity vectors are printed with 7 significant digits; compare to half a unit of the last digit.
SPEC_PRINTED_ATOL = 5e-8

#: Pure float64 geometry round trips (a handful of flops on metre-scale numbers).
GEOM_ATOL_M = 1e-9
GEOM_ATOL_PX = 1e-6
