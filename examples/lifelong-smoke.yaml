# The smoke demo (make demo): three tasks, every phase of SimKnoT with tiny numbers.
# The first task learns from scratch (empty knowledge base); the second and third transfer
# from the most similar entry consolidated before them.
name: pendulums-smoke
method: simknot            # simknot | simknot-lss | sac | sac-fbo
budget: smoke              # smoke | cpu | paper | {profile: cpu, total_steps: 20000, ...}
seeds: [0]
knowledge_base: null       # a knowledge-base id; null = a new, empty one
baseline: true             # also train each task from scratch (Eq. 6.1)
tasks:
  - {name: ip-dense, env_id: InvertedPendulum-v5, reward: dense}
  - {name: idp, env_id: InvertedDoublePendulum-v5}
  - {name: ip-dense-again, env_id: InvertedPendulum-v5, reward: dense}
