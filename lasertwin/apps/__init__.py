"""Front-ends: what a user runs, on top of the loop.

* :mod:`.trial`: one trial (TrialConfig -> run_trial); :mod:`.study`: the paper's study;
* :mod:`.sweep`, :mod:`.sensitivity`, :mod:`.calibrate`, :mod:`.unknowns`: many trials;
* :mod:`.envs`: Gymnasium environments; :mod:`.region`: region-heating trials and studies;
* :mod:`.viz`: Rerun recordings; :mod:`.perf`: the benchmarks (``lasertwin bench``);
* :mod:`.gridcheck`: the grid accuracy contract (Richardson); :mod:`.gridref`: its depth part against
  an independent solver; :mod:`.ci_gate`: CI's study gate;
* :mod:`.cli`: the ``lasertwin`` command.
"""
