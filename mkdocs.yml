site_name: ris-uav-env
site_description: RIS-assisted UAV communication (Li et al., IEEE WCL 2020) as Gymnasium environments, with the paper's optimiser and trained agents
repo_name: ris-uav-env
docs_dir: docs
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/results.py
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
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - pymdownx.arithmatex
plugins:
  - search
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
      - Vector envs: envs/vector.md
  - Tutorials:
      - Training an agent: tutorials/training.md
      - Comparing with SCA: tutorials/compare.md
      - Adding a variant: tutorials/variant.md
  - Results:
      - Overview: results.md
      - Figs. 2 and 3: results/reproduce.md
      - Agents vs SCA: results/agents/evaluation.md
      - Generalist: results/generalist/summary.md
      - SCA speed: results/sca_scaling.md
      - Throughput: results/bench.md
      - Realistic RIS: results/variants/variants.md
      - Realistic RIS with policies: results/variants/variants_agents.md
      - Realistic RIS, estimate per slot: results/variants/slot-refresh/variants_agents.md
      - Several users, BCD-SCA timing: results/multiuser/timing-T740/baselines.md
      - Several users: results/multiuser/baselines.md
      - Several users, agents (T = 200 s): results/multiuser/agents-T200.md
      - Several users, agents (T = 740 s): results/multiuser/agents-T740.md
      - Several users, DAgger stages: results/multiuser/stages/README.md
      - Several users, min rate against T: results/multiuser/min_rate_vs_T.md
  - API reference:
      - Core (ris_uav_env): api/core.md
      - Baselines: api/baselines.md
      - Agents: api/agents.md
