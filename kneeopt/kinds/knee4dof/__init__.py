"""Problem kind 'knee4dof': the 4-DoF RRPP+4-SPS knee of seed 001 and everything that is only its own.

- :mod:`.model`: the mechanism (URDF writer), its insertion points (Table 6.6) and prescribed
  length curves (Table 6.5).
- :mod:`.dh`: its Denavit-Hartenberg description (Table 6.4, Eq. 6.6-6.9).
- :mod:`.placement`: placing the model in a measured workspace (Eq. 6.10-6.15).
- :mod:`.closest`: the sequential closest reachable pose and pose errors (6.3.2).
- :mod:`.ligaments`: ligament lengths along poses and the Gauss-Newton adjustment (6.4.1, 6.5).
- :mod:`.synthetic`: a workspace the model makes itself, for tests and the shipped example.
- :mod:`.nlp`: the closest-pose and adjustment NLPs on :mod:`kneeopt.nlp`.
- :mod:`.kind`: the problem kind 'knee4dof' (file spec, stages, typed result, writer).
"""
