site_name: ris-uav-env
site_description: RIS-assisted UAV communication (Li et al., IEEE WCL 2020) as Gymnasium environments, with the paper's optimiser and trained agents
repo_name: ris-uav-env
docs_dir: docs
# Every page in the nav, every link resolved: --strict turns these into errors.
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/results.py
  - docs/hooks/doctest_blocks.py
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.arithmatex
plugins:
  - search
  # An env page shows its observation class (ris_uav_env.multiuser.MultiUserObservation), which the API
  # reference shows as well: a cross-reference goes to the copy nearest the page it is on.
  - autorefs:
      resolve_closest: true
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
nav:
  - Home: index.md
  - Environments:
      - RisUav-v0: envs/risuav-v0.md
      - RisUavRandom-v0: envs/risuav-random-v0.md
      - RisUavMultiUser-v0: envs/risuav-multiuser-v0.md
      - "Several UAVs: RisUavMultiUav-v0": multi-uav.md
      - Vector envs: envs/vector.md
  - Tutorials:
      - Training an agent: tutorials/training.md
      - Comparing with SCA: tutorials/compare.md
      - Adding a setting: tutorials/variant.md
  - The ris-uav command: cli.md
  - The benchmark:
      - The benchmark: benchmark.md
      - The leaderboard: leaderboard.md
      - "Record: the leaderboard run": results/benchmark/leaderboard/README.md
      - "Record: the leaderboard's tables": results/benchmark/leaderboard/benchmark.md
  - Scaling out (Ray, RLlib): scaling.md
  - The functional JAX env: jax.md
  - PPO in JAX: jax-ppo.md
  - Results:
      - Overview: results.md
      - The published agent numbers (test range):
          - Every agent, scored once: results/test-range.md
          - "Record: commands and protocol": results/test-range/README.md
          - "Record: the table": results/test-range/summary.md
          - "Record: RisUav-v0 PPO and SAC": results/test-range/paper/evaluation.md
          - "Record: generalist": results/test-range/generalist/summary.md
          - "Record: 1-bit policy": results/test-range/variants/agent-bits1.md
          - "Record: 2-bit policy": results/test-range/variants/agent-bits2.md
          - "Record: CSI 0.1 policy": results/test-range/variants/agent-csi0.1.md
          - "Record: several users, T = 200 s": results/test-range/multiuser/agents-T200.md
          - "Record: several users, T = 740 s": results/test-range/multiuser/agents-T740.md
          - "Record: cross-CPU spread of the pins": results/test-range/pin_spread.md
          - "Record: cross-CPU spread, every draw": results/test-range/pin_spread_all.md
      - The paper and SCA:
          - Figs. 2 and 3, SCA speed: results/paper-reproduction.md
          - "Record: Figs. 2 and 3": results/reproduce.md
          - "Record: SCA speed": results/sca_scaling.md
      - Learned policies:
          - Agents vs SCA: results/learned-policies.md
          - "Record: evaluation": results/agents/evaluation.md
          - "Record: training and learning curves": results/agents/README.md
      - Generalist:
          - RisUavRandom-v0 generalist: results/generalist-policy.md
          - "Record: 100 held-out instances": results/generalist/summary.md
          - "Record: 300 more (confirmation)": results/generalist/confirm/summary.md
          - "Record: PPO fine-tuning, not shipped": results/generalist/finetune_attempt/summary.md
          - "Candidates: network and seed": results/generalist/candidates/README.md
          - "Candidate: 256-256, seed 0": results/generalist/candidates/256-256-seed0/summary.md
          - "Candidate: 64-64, seed 1": results/generalist/candidates/64-64-seed1/summary.md
          - "Candidate: 64-64, seed 2": results/generalist/candidates/64-64-seed2/summary.md
      - Realistic RIS:
          - b-bit phases and imperfect CSI: results/realistic-ris.md
          - "Record: the sweep": results/variants/variants.md
          - "Record: the sweep with policies": results/variants/variants_agents.md
          - "Record: estimate per slot": results/variants/slot-refresh/variants.md
          - "Record: estimate per slot, with policies": results/variants/slot-refresh/variants_agents.md
          - "Record: speed": results/variants/bench.md
          - "Record: 1-bit policy": results/variants/agent-bits1.md
          - "Record: 2-bit policy": results/variants/agent-bits2.md
          - "Record: CSI 0.1 policy": results/variants/agent-csi0.1.md
          - "The 2-bit DAgger clone: selection": results/variants/bits2-selection/README.md
          - "Record: 2-bit selection on validation draws": results/variants/bits2-selection/agent-bits2.md
      - Practical RIS:
          - Phase-dependent amplitude: results/practical-ris.md
          - "Records: commands": results/practical/README.md
          - "Record: R-bar against beta_min and alpha": results/practical/practical.md
          - "Record: the per-point DAgger clones of the sweep": results/practical/sweep-clones/README.md
          - "Record: R-bar against beta_min and alpha, with the agent": results/practical/agent-sweep/practical.md
          - "Record: optimality at M = 90": results/practical/optimality.md
          - "Record: cost of a step": results/practical/bench/bench.md
          - "Record: hover points a policy can aim at": results/practical/expected-hover/expected_hover.md
          - "Record: DAgger, best point per draw": results/practical/clone-s0/README.md
          - "Record: DAgger, expected-rate point": results/practical/clone-expected-s0/README.md
          - "Record: the clones, validation draws": results/practical/clone-validation/agents.md
          - "Record: the chosen clone, test draws": results/practical/clone-test/agents.md
          - "Record: cost of a step, functional env too": results/practical/bench-jax/bench.md
          - "Record: float32 against float64": results/practical/float32/float32.md
          - "Record: NumPy optimisers before and after the array namespace": results/practical/numpy_before_after/numpy_before_after.md
          - "Record: PPO fine-tune, training": results/practical/agent-train/README.md
          - "Record: PPO fine-tune, validation draws": results/practical/agents-validation/agents.md
          - "Record: PPO fine-tune, test draws": results/practical/agents-test/agents.md
      - Several users:
          - RisUavMultiUser-v0 results: results/multi-user.md
          - "Record: baselines": results/multiuser/baselines.md
          - "Record: BCD-SCA timing": results/multiuser/timing-T740/baselines.md
          - "Record: agents, T = 200 s": results/multiuser/agents-T200.md
          - "Record: agents, T = 740 s": results/multiuser/agents-T740.md
          - "Record: min rate against T": results/multiuser/min_rate_vs_T.md
          - "Record: b-bit RIS and imperfect CSI": results/multiuser/composition/composition.md
          - "Record: the same in random layouts": results/multiuser/composition/random_layouts/composition.md
          - "DAgger stages": results/multiuser/stages/README.md
          - "Stage 1, T = 200 s": results/multiuser/stages/T200-stage1.md
          - "Stage 2, T = 200 s": results/multiuser/stages/T200-stage2.md
          - "Stage 1, T = 740 s": results/multiuser/stages/T740-stage1.md
          - "Stage 2, T = 740 s": results/multiuser/stages/T740-stage2.md
          - "Record: throughput": results/multiuser/bench/bench.md
      - Several UAVs:
          - "Record: the cyclic hover heuristic": results/multi_uav/heuristic.md
          - "Record: BCD-SCA, the heuristic and the bound": results/multi_uav/bcd.md
          - "Record: BCD-SCA from the bound's groups, the configuration bound": results/multi_uav/bound_groups/bcd.md
          - "Record: rates against T": results/multi_uav/rates_vs_T/README.md
          - "Record: one BCD-SCA flight": results/multi_uav/bcd_figure.md
          - "Record: RLlib multi-agent learners": results/multi_uav/learners/learners.md
          - "Record: RLlib multi-agent learners, seed 1": results/multi_uav/learners/seed1/learners.md
          - "Record: RLlib IPPO, shared PPO and MAPPO": results/multi_uav/learners/mappo/learners.md
          - "Record: RLlib IPPO, shared PPO and MAPPO, seed 1": results/multi_uav/learners/mappo/seed1/learners.md
      - Moving users:
          - Moving ground users: results/mobility.md
          - "Record: one user, speed sweep": results/mobility/paper/sweep.md
          - "Record: four users, speed sweep": results/mobility/four-users/sweep.md
          - "Figure table: one user, speed sweep": results/mobility/paper/speed_sweep.md
          - "Figure table: four users, speed sweep": results/mobility/four-users/speed_sweep.md
          - "Record: test sweep, random layouts": results/mobility/test-random/sweep.md
          - "Record: the clone on the test sweep, random layouts": results/mobility/test-random/speed_sweep.md
          - "Record: test sweep, paper geometry": results/mobility/test-paper/sweep.md
          - "Record: the clone on the test sweep, paper geometry": results/mobility/test-paper/speed_sweep.md
          - "Record: compute": results/mobility/timing.md
          - "Record: PPO training": results/mobility/agent-train/README.md
          - "Record: PPO on the test range": results/mobility/agent-test/agent.md
          - "Record: the track clone, training": results/mobility/agent-imitate/README.md
          - "Clone, validation: DAgger": results/mobility/agent-imitate/validation/dagger.md
          - "Clone, validation: fine-tuned": results/mobility/agent-imitate/validation/finetune.md
          - "Clone, validation: second fine-tune": results/mobility/agent-imitate/validation/finetune2.md
          - "Record: the clone on the test range": results/mobility/agent-imitate/test/random.md
          - "Record: the clone, paper geometry": results/mobility/agent-imitate/test/paper.md
          - "Four users: validation": results/mobility/agent-imitate/four-users/validation.md
          - "Record: SAC from scratch, training": results/mobility/agent-sac/README.md
          - "Record: SAC on the test range": results/mobility/agent-sac/test.md
      - Propulsion energy:
          - Energy-efficient flight: results/energy.md
          - "Record: EE against T": results/energy/ee_vs_T.md
          - "Record: PPO, validation draws": results/energy/agents_T740_validation.md
          - "Record: PPO, test draws": results/energy/agents_T740_test.md
          - "Record: Dinkelbach-SCA timing": results/energy/timing.md
          - "Record: env speed with the energy in every step": results/energy_env/before_after.md
      - PPO in JAX:
          - "Record: JAX PPO against SB3 PPO": results/jax/ppo/summary.md
          - "Record: configuration on validation draws": results/jax/ppo/selection.md
          - "Record: SB3 PPO's steps to 0.99, validation draws": results/jax/ppo/sb3_steps.md
          - "Record: compilation against the run": results/jax/ppo/compile_split.md
          - "Record: several seeds in one program": results/jax/seeds/README.md
          - "Record: several seeds in one program, the table": results/jax/seeds/seeds.md
      - Throughput and Ray:
          - Throughput, Ray vs local: results/benchmarks.md
          - "Record: throughput": results/bench.md
          - "Record: Ray vs local pool": results/ray/bench.md
          - "Record: Ray vs local pool, earlier run": results/ray/earlier/bench.md
          - "Record: Ray cluster prediction": results/ray/scaling.md
          - "Record: before and after the refactor": results/refactor/before_after.md
          - "Record: results after the refactor": results/refactor/compare_results.md
          - "Record: before and after the flight core": results/refactor/flight_core.md
          - "Record: shipped policies before and after the flight core": results/refactor/rollouts.md
          - "Record: settings as parts, every record rerun": results/refactor/issue31/README.md
          - "Record: settings as parts, the reruns against 871e421": results/refactor/issue31/compare_results.md
          - "Record: settings as parts, two reruns against 6fbb75a": results/refactor/issue31-6fbb75a/compare_results.md
          - "Record: settings as parts, speed": results/refactor/bench-parts/README.md
          - "Record: settings as parts, ris-uav bench": results/refactor/bench-parts/bench.md
          - "Record: reset fast path and every core, speed": results/refactor/bench-cores/README.md
          - "Record: reset fast path and every core, ris-uav bench": results/refactor/bench-cores/bench.md
          - "Record: no slow XLA powers, speed": results/refactor/bench-xla/README.md
          - "Record: no slow XLA powers, ris-uav bench": results/refactor/bench-xla/bench.md
          - "Record: the functional JAX env": results/jax/bench.md
          - "Record: float32 against float64": results/jax/float32.md
          - "Record: float32 against float64, before issue 31": results/jax/float32_before.md
          - "Record: NumPy envs before and after the array-namespace leaves": results/jax/numpy_before_after.md
      - The README's times and the test tiers:
          - "Record: the quoted times": results/readme_times/times.md
          - "Record: the test tiers": results/readme_times/tiers.md
          - "Record: .ci/run on a fresh clone": results/readme_times/ci.md
          - "Record: ris-uav --help wall time": results/cli/help_time.md
  - Code layout: layout.md
  - API reference:
      - Core (ris_uav_env): api/core.md
      - Baselines: api/baselines.md
      - Agents: api/agents.md
