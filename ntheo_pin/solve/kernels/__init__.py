"""Compiled (numba) kernels of the solvers, split by concern; this package file imports no numba.

Modules, bottom first (each imports only those above it):

- :mod:`.layout` (numba-free): the packed instrument constants ``prm`` as named
  indices, the tolerances with their reasons, the status / case / hint / side codes;
- :mod:`.jit`: the decorators; :mod:`.atan2`: the kernels' atan2;
- :mod:`.roots`: polynomial roots (the quartic in z, the counted real quartic);
- :mod:`.geometry`: per-target geometry (the forward check, the orthogonal estimate,
  faces, the reduction of a target to its scalar equation, Newton's step, a root's line);
- :mod:`.certificates`: intervals holding one root per arc, certified Newton roots;
- :mod:`.fast`: the certified quartic-free fast paths (the fused two-arc case once);
- :mod:`.general`: the quartic path and face selection over its candidate slots;
- :mod:`.drivers`: loops over targets (serial, parallel chunks) and the Python entry points;
- :mod:`.linear` (the paper's linear model and its exact diagnosis), :mod:`.limits` (best
  in-limit pointing), :mod:`.lines` (raw lines of URDF chains).

Call map: one target of ``theo.aim(T, face=1)`` (numba backend), from the entry point
to the roots:

```text
    exact.aim_exact -> exact._aim_numba -> drivers.aim_face_numba -> drivers.run_kernel
      -> drivers.face_serial | face_parallel -> drivers.face_range -> drivers.face_row:
         fast.fast_one                         the usual case, in scalars
           geometry.reduce_target, on_axis     alpha, rho, Q0, qc, qs, ... (Reduced)
           fast.two_arc_lines
             certificates.front_cert           one sigma = +1 root per arc, proved
             certificates.front_root x 2       -> branch_root -> branch_newton -> geometry.newton_step
             geometry.line_at x 2              back-substitution: range, theta1, theta2
           geometry.face_of, estimate_cs, pick_key   face selection
           geometry.check_pose, accepted       the forward-kinematics check
         else general.face_general (with fast_one's hint):
           fast.fast_face -> fast.fast_lines   two_arc_lines again (unless the hint says count),
                                               the two-branch case, or the counted lines
                                               (fast.count_lines -> roots.line_count,
                                               roots.quartic_real, certificates.branch_newton)
           else general.quartic_lines          roots.quartic_complex (or roots.degree1_starts),
                                               Newton on each branch, check, dedup
```

Every kernel module is hashed into the cache key of :mod:`ntheo_pin.numba_setup`
(moving code never runs a stale kernel).  Import the modules where a compiled kernel
is called, not at the top of a numpy module: importing numba costs about 0.3 s.
"""
