# The first two tasks of Table 6.2's sequence A: Swimmer, then IDP (Swimmer -> IDP hurt in
# the seed, Fig. 6.2). Same seeds and budget as examples/sequence-a.yaml.
name: table-6.2-sequence-a-prefix
method: simknot
budget: cpu
seeds: [0, 1, 2]
knowledge_base: null
baseline: true
tasks:
  - {name: swimmer, env_id: Swimmer-v5}
  - {name: idp, env_id: InvertedDoublePendulum-v5}
