# The six discrete tasks of the seed's Table 4.1 as a lifelong sequence at the `cpu` budget
# (30,000 episodes per task; `paper` is the seed's 300,000). Acrobot, Mountain Car and
# Pendulum use the seed's grids (`discretize: seed`: 6400x3, 400x3, 640x20). Tables 4.2-4.4
# themselves come from `simknot experiment value-tables`.
name: table-4-tasks
method: simknot
budget: cpu
seeds: [0, 1, 2]
knowledge_base: null
baseline: true
discrete_similarity: state
tasks:
  - {name: FL, env_id: FrozenLake-v1}
  - {name: F8, env_id: FrozenLake-v1, env_kwargs: {map_name: 8x8}}
  - {name: TA, env_id: Taxi-v4}
  - {name: AC, env_id: Acrobot-v1, discretize: seed}
  - {name: MC, env_id: MountainCar-v0, discretize: seed}
  - {name: PE, env_id: Pendulum-v1, discretize: seed}
