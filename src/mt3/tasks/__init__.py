"""mt3.tasks: the benchmark's definition, apart from the physics in `mt3.sim`.

- `family`: keyframes, `Family` (code: demonstrator, success predicate, phrasings), `MicroSkill`.
- `families/`: one module per macro family.
- `registry`: the micro-skill table (`data/micro_skills.csv`, data) and the paper's task tables.
- `suite`: `SuiteConfig`, `Task`, `TaskSuite` (instances, scenes, distractors), presets.
- `episode`: an episode's world, perturbed grasp and command; `demonstrator`: scripted demos.
- `predicates`: success primitives read from simulator state; `env`: the gymnasium env.
"""
