"""The exoskeleton glove of seed 002 in simulation.

* :mod:`handsim.sim.actuators` — the series elastic drives (SEA) and sensor models;
* :mod:`handsim.glove.bench` — the bench: no-load identification, load-cell pushes;
* :mod:`handsim.glove.estimators` — model-based (backlash) and model-free (LASSO)
  force and motor-position prediction, the order and λ sweeps;
* :mod:`handsim.glove.control` — force control (feed-forward + feedback);
* :mod:`handsim.glove.slip` — the slip-grasp policy and its baselines;
* :mod:`handsim.glove.experiments` — the runs behind ``handsim glove``.
"""
