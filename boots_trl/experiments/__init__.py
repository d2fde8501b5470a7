"""The paper's experiments, each a config dataclass, ``validate`` and ``run(cfg) -> dict``:
``toy`` (`fig:random-MDP`), ``q_complexity`` (`sec:random_mdp`) and ``ablation``
(`fig:oracle-planning`, `fig:ablation-horizon`). Recipes are thin entry points over them."""
