"""No test compares floats from two code paths, two processes or a committed record bit for bit.

The last bits of a float depend on the CPU's kernels (OpenBLAS's core type, NumPy's SIMD dispatch,
torch's ATen capability), so such comparisons pass on one machine and fail on another. This checker
reads every test with ``ast`` and flags an exact comparison (``==``/``!=`` on anything but a literal,
a length, a shape or a set of names; ``assert_array_equal``, ``array_equal``, ``assert_equal``) in a
test that crosses paths: one that reads a committed record or a JSON output, runs a vector env beside
single ones, runs the JAX functional backend, or starts another process. Such a test compares with
``conftest.assert_close`` (relative tolerance ``CROSS_PATH_RTOL`` = 1e-9) or ``pytest.approx``.
Bit-identity stays where the same code runs twice in one process, or where the values are integers,
booleans or copies: ALLOWED names those tests, each with why.
"""

from __future__ import annotations

import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent
EXACT_CALLS = {"assert_array_equal", "array_equal", "assert_equal", "array_equiv"}
# A name or attribute in a test's body that shows it crosses code paths, processes or records.
CROSSING = {
    "make_vec": "a vector env beside single envs",
    "load": "a committed record or a JSON output",
    "loads": "a committed record or a JSON output",
    "functional": "the JAX functional backend",
    "subprocess": "another process",
    "ProcessPoolExecutor": "another process",
    "n_jobs": "worker processes",
    "map_tasks": "worker processes",
}
# "file::test": why its exact comparisons are meant (the same code twice in one process, integers, copies).
ALLOWED = {
    "test_conformance_multi_uav.py::test_single_and_vector_fly_alike": (
        "the slot (an int), the separation status (a string) and the projected and clipped flags (booleans)"
    ),
    "test_conformance_multi_uav.py::fly_single_and_functional": (
        "the slot (an int), the separation status (a string) and the projected and clipped flags (booleans)"
    ),
    "test_bounded_load.py::poisoned": "zip member sizes are ints",
    "test_bounded_load.py::test_a_load_of_the_zip_bomb_stays_under_1_gb": "byte counts are ints",
    "test_inputs.py::test_functional_actions_are_checked_and_nan_is_guarded_under_jit": (
        "the same jitted step twice in one process: the guard replaces the action by the zero action"
    ),
    "test_jax_ppo.py::test_ris_uav_evaluate_scores_a_jax_trained_policy": "env_kwargs is the literal it was given",
    "test_jax_ppo.py::test_train_seeds_split_over_two_cpu_devices_write_a_run_each": (
        "seeds and device counts are ints; the weights compare with a tolerance"
    ),
    "test_practical_sweep.py::test_the_command_writes_the_record_with_the_agents_curve": (
        "names and lists of names; the baselines' values are JSON copies of the sweep record's (a float's repr"
        " reads back exactly), the agent's compare with a tolerance"
    ),
    "test_benchmark.py::test_a_committed_records_tables_are_rendered_from_its_json": (
        "the text between the tables' numbers (strings); the numbers compare within one unit of their last place"
    ),
    "test_layers.py::_graph": "sets of module names",
    "test_layers.py::test_function_level_imports_only_keep_an_extra_lazy": "sets of module names",
    "test_safe_resume.py::test_restore_equals_sb3_load_of_a_clean_checkpoint": (
        "tensors and statistics read back from the files they were saved to (copies, nothing recomputed)"
    ),
    "test_benchmark.py::test_quick_recipe_run_resumes_adds_an_entry_and_refuses_a_used_folder": (
        "seeds, names and shapes; the resumed record is the JSON it read, copied (nothing is recomputed)"
    ),
    # Integers, strings, booleans or literals read back from a record (no computed float is compared).
    "test_agents.py::test_training_writes_models_checkpoints_and_evaluations": "env_kwargs and timesteps are ints",
    "test_agents.py::test_resume_continues_from_the_latest_checkpoint": "timesteps are ints",
    "test_agents.py::test_evaluate_on_two_draws_writes_valid_json": "env_kwargs is the literal it was given",
    "test_bench.py::test_quick_bench_writes_json_markdown_and_profile": "a command line",
    "test_figures.py::test_animate_writes_a_gif_and_its_record_and_keeps_an_existing_one": "kwargs given, pixel sizes",
    "test_generalist.py::test_smoke_run_writes_valid_outputs": "call counts and seeds",
    "test_generalist.py::test_reproduce_adds_the_learned_curve": "a boolean check",
    "test_generalist.py::test_first_draw_shifts_the_seeds": "seeds",
    "test_mobility.py::test_sweep_and_figure_commands": "kwargs given, (speed, seed) pairs",
    "test_mobility.py::test_timing_command_tables_the_sweeps_and_times_four_user_mpc": "sweep names and counts",
    "test_multiuser.py::test_vector_env_equals_single_envs": "schedules are user indices (its floats: assert_close)",
    "test_ray.py::test_tune_sweep_of_two_trials_resumes_a_killed_trial": "process ids",
    "test_ray.py::test_without_an_address_a_private_ray_starts_beside_a_running_cluster": "ports and counts",
    "test_realistic.py::test_evaluate_flies_a_continuous_policy_on_the_setting_of_env_kwargs": "baseline names",
    "test_realistic.py::test_evaluate_scores_a_variant_policy_against_its_variants_baselines": "model paths",
    "test_agents.py::test_packed_normalisation_matches_vecnormalize": "timesteps and algorithm names",
    "test_compare.py::test_compare_serves_the_random_instances_and_the_random_multiuser_layouts": "two layouts differ",
    "test_flight_core.py::test_multiuser_vector_env_with_a_phase_model_equals_the_single_envs": "served user, done",
    "test_imitation.py::test_defaults_are_the_shipped_generalists_training_arguments": "command-line arguments",
    "test_imitation.py::test_imitate_cli_clones_for_the_practical_ris": "kwargs given, the expert's name",
    "test_inputs.py::test_random_variant_refuses_the_fields_it_draws": "fields given as literals",
    "test_jax_ppo.py::test_the_run_folder_holds_a_policy_that_flies_the_numpy_env": "kwargs and timesteps given",
    "test_mobility_agent.py::test_imitate_track_then_evaluate_at_speed_zero": "kwargs given",
    "test_mobility_agent.py::test_shipped_clone_reproduces_its_first_test_draw": "a speed looked up by its value",
    "test_multiuser_agents.py::test_shipped_policy_reproduces_its_committed_first_draw": "paths and algorithm names",
    "test_multiuser_baselines.py::test_composition_report_writes_its_files_and_refuses_a_used_out": "a file kept",
    "test_readme.py::test_citation_and_license_match_the_package": "version strings",
    "test_reproduce.py::test_reproduce_writes_figures_tables_and_provenance": "curve names",
    "test_safe_load.py::test_evaluate_and_warm_start_use_a_zip_with_payloads_in_what_they_do_not_need": "kwargs",
    "test_scenario.py::test_override_one_field_and_replace": "a dataclass and its pickled copy",
    "test_sweep.py::test_local_sweep_writes_one_table_and_skips_finished_runs": "timesteps, mtimes; two runs differ",
    "test_toy_setting.py::test_the_return_is_the_capped_rate_and_the_vector_env_equals_the_single_envs": "done flags",
    "test_trust.py::test_a_model_trained_with_random_phases_is_evaluated": "kwargs given",
    "test_trust.py::test_sigint_saves_a_model_that_resume_continues": "exit status and timesteps",
    "test_vector.py::test_info_matches_sync_vector_env_of_the_single_env": "a mode name",
    "test_executor.py::test_local_results_come_in_task_order": "integer tasks",
    "test_ray.py::test_sweep_on_ray_equals_the_local_pool": "(T, seed) pairs (the numbers: assert_records_close)",
    "test_ray.py::test_sweep_survives_a_killed_worker": "(T, seed) pairs (the numbers: assert_records_close)",
    "test_readme.py::test_the_main_command_is_the_committed_record_of_the_readme_table": "command lines, table cells",
    "test_readme.py::test_the_quoted_times_are_measured": "command lines",
    # Copies: a value written and read back, or kept where an operation had to leave it unchanged.
    "test_cli_safety.py::test_variants_report_rewrites_its_own_report_in_place": "a report redone keeps its draws",
    "test_energy.py::test_energy_scores_resume_keeps_the_scored_draws_and_scores_the_rest": "kept draws are copies",
    "test_env.py::test_pickle_round_trip_mid_episode": "a pickled clone steps the same code on the same bits",
    "test_flight_core.py::test_a_random_layout_is_pinned_by_a_reset_option": "pinned and kept layouts are copies",
    "test_jax_ppo.py::test_a_short_run_beats_its_initial_policy_and_is_a_function_of_its_seed": "saved parameters",
    "test_mobility.py::test_vector_env_installs_one_path_per_sub_env": "an installed path is a copy",
    "test_multiuser_agents.py::test_init_from_continues_a_clone_from_its_own_flights": "kept normalisation",
    "test_safe_load.py::test_shipped_zips_read_safely_as_sb3_loads_them": "bounds read back; one torch model twice",
    "test_warm_start.py::test_warm_start_begins_at_the_init_policy_and_records_it": "weights copied from the init",
    "test_warm_start.py::test_init_log_std_replaces_the_init_models": "log_std set to a constant",
    # The same code twice in one process.
    "test_clipping.py::test_out_of_bound_action_equals_the_bound_in_the_vector_env": "two vector envs, one clipped",
    "test_flight_core.py::test_a_b_bit_ris_set_on_the_estimate_by_brute_force": "the same moves in two single envs",
    "test_realistic.py::test_vector_env_matches_single_envs_and_seeding_is_deterministic": "one seed run twice",
    "test_trust.py::test_a_failed_vector_reset_leaves_every_sub_env_as_it_was": "two vector envs, one failed reset",
    "test_warm_start.py::test_variants_agent_on_a_csi_variant": "one model scored twice; x / x == 1.0",
    "test_inputs.py::test_channels_that_overflow_the_snr_are_refused_in_every_env": "a flight kept after a refusal",
    "test_variants.py::test_make_vec_is_native_and_matches_k_single_envs": "sub-envs drawn by the single env's code",
}


def _name(node: ast.AST) -> str:
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.Name):
        return node.id
    return ""


def _crossings(function: ast.AST) -> set[str]:
    found = set()
    for node in ast.walk(function):
        name = _name(node)
        if name in CROSSING:
            found.add(CROSSING[name])
    return found


def _is_exact_literal(node: ast.AST) -> bool:
    """A string, int, bool or None literal (or a container of them): `==` on it compares no computed float."""
    if isinstance(node, ast.Constant):
        return not isinstance(node.value, float)
    if isinstance(node, ast.List | ast.Tuple | ast.Set):
        return all(_is_exact_literal(e) for e in node.elts)
    return False


# Attributes that are no computed float: `obs.shape == (6,)`.
EXACT_ATTRIBUTES = {"shape", "dtype", "ndim", "size", "name"}
# Calls whose result is no computed float (`len(record["x"]) == 3`, `set(record) == {...}`, seeds), or states its
# tolerance (`approx`).
EXACT_WRAPPERS = {"len", "set", "sorted", "str", "int", "bool", "type", "keys", "isinstance", "frozenset", "approx"}
EXACT_WRAPPERS |= {"test_seeds", "validation_seeds", "train_seeds"}


def _exact_comparisons(function: ast.AST) -> list[int]:
    """Line numbers of the exact float comparisons in one test."""
    lines: list[int] = []
    differs: set[int] = set()
    for node in ast.walk(function):
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            differs.update(id(n) for n in ast.walk(node.operand))  # `not array_equal`: a check that two differ
        elif isinstance(node, ast.Call) and _name(node.func) in EXACT_CALLS and id(node) not in differs:
            lines.append(node.lineno)
        elif isinstance(node, ast.Compare) and any(isinstance(op, ast.Eq | ast.NotEq) for op in node.ops):
            sides = [node.left, *node.comparators]
            if any(_is_exact_literal(s) for s in sides):
                continue
            if any(isinstance(s, ast.Call) and _name(s.func) in EXACT_WRAPPERS for s in sides):
                continue
            if any(isinstance(s, ast.Attribute) and s.attr in EXACT_ATTRIBUTES for s in sides):
                continue
            lines.append(node.lineno)
    return lines


def _tests() -> list[tuple[str, ast.FunctionDef]]:
    found = []
    for path in sorted(TESTS.glob("test_*.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef):
                found.append((f"{path.name}::{node.name}", node))
    return found


def test_no_exact_float_comparison_across_paths() -> None:
    flagged = []
    for key, function in _tests():
        crossings = _crossings(function)
        if not crossings or key in ALLOWED:
            continue
        for line in _exact_comparisons(function):
            flagged.append(f"{key} line {line} ({', '.join(sorted(crossings))})")
    assert not flagged, "exact comparison of floats across paths; use conftest.assert_close:\n" + "\n".join(flagged)


def test_the_allow_list_is_not_stale() -> None:
    """Every allowed test still exists, still crosses paths and still compares exactly."""
    tests = dict(_tests())
    stale = [key for key in ALLOWED if key not in tests or not _exact_comparisons(tests[key])]
    stale += [key for key in ALLOWED if key in tests and not _crossings(tests[key])]
    assert not stale, stale


def test_the_checker_flags_the_comparisons_that_failed_on_another_cpu() -> None:
    """Issue 32's two failures, as they were written: a vector env's reward against a single env's with ``==``,
    and an evaluation's rates against a committed record's with ``==``."""
    source = """
def test_vector():
    envs = gym.make_vec("X-v0", num_envs=2)
    obs, reward, *_ = envs.step(actions)
    o, r, *_ = single.step(actions[0])
    np.testing.assert_array_equal(obs[0], o)
    assert reward[0] == r

def test_record():
    committed = json.loads(path.read_text())
    assert record["average_rate"]["HT"][:2] == committed["average_rate"]["HT"][:2]
    assert record["average_rate"]["PPO"][0] == pytest.approx(committed["average_rate"]["PPO"][0], rel=1e-9)
"""
    vector, record = ast.parse(source).body
    assert _crossings(vector) and _exact_comparisons(vector) == [6, 7]
    assert _crossings(record) and _exact_comparisons(record) == [11]
