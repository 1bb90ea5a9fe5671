"""Plant known bugs, one at a time, in a temporary copy, and check that the tests catch them.

    python tests/mutants.py            # every mutant; prints caught/planted
    python tests/mutants.py -k c_norm  # those whose name contains c_norm
    python tests/mutants.py --list

Each mutant replaces one exact piece of source text (it must occur exactly
once, or the mutant is reported stale) and names the tests that should fail.
A mutant is caught when those tests fail. The copy compiles its own kernels
(robustvt keys its numba cache on a hash of its sources), so nothing of a
mutant survives it. Not part of the test suite: it runs the chosen tests
once per mutant, a few minutes in all.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: (name, file, original text, planted text, tests that must fail)
MUTANTS = [
    (
        "run_design_not_fed_the_found_worlds",
        "robustvt/pipeline.py",
        "worlds=worlds if settings.feed else ()",
        "worlds=()",
        ["tests/test_budget.py::test_the_design_avoids_a_world_only_the_proof_finds"],
    ),
    (
        "world_encoding_off_centre",
        "robustvt/design/worlds.py",
        "u = 0.5 * (y + 1)",
        "u = 0.5 * (y + 0.9)",
        ["tests/test_budget.py::test_a_world_is_the_same_point_in_the_cube_it_came_from"],
    ),
    (
        "world_encoding_forgets_the_ball_map",
        "robustvt/design/worlds.py",
        "return 0.5 * (y * two / max(inf, 1e-300) + 1)",
        "return 0.5 * (y + 1)",
        ["tests/test_budget.py::test_a_world_is_the_same_point_in_the_cube_it_came_from"],
    ),
    (
        "budget_share_of_the_whole_not_of_what_is_left",
        "robustvt/pipeline.py",
        "st = Stage(name, share, share * self.left(), self._clock)",
        "st = Stage(name, share, share * self.seconds, self._clock)",
        ["tests/test_budget.py::test_the_budget_shares_by_weight_and_passes_on_what_a_stage_leaves"],
    ),
    (
        "advice_calls_refuted_gains_found",
        "robustvt/design/advice.py",
        'if v.evidence == "refuted":\n        return (',
        'if v.evidence == "refuted!":\n        return (',
        ["tests/test_budget.py::test_the_advice_never_says_passes_of_gains_a_stage_refuted"],
    ),
    (
        "rate_proof_forgets_the_falling_side",
        "robustvt/analysis/latency.py",
        'for k in ("rate", "standing") for s in "+-"]',
        'for k in ("rate", "standing") for s in "+"]',
        ["tests/test_latency.py::test_the_rate_proof_bounds_each_sign_where_one_side_dominates"],
    ),
    (
        "rate_proof_forgets_the_rising_side",
        "robustvt/analysis/latency.py",
        'for k in ("rate", "standing") for s in "+-"]',
        'for k in ("rate", "standing") for s in "-"]',
        ["tests/test_latency.py::test_the_rate_proof_bounds_each_sign_where_one_side_dominates"],
    ),
    (
        "cmaes_path_in_the_wrong_metric",
        "robustvt/validation/cmaes.py",
        "self.B @ (w[: self.mu] @ z[: self.mu])",
        "(w[: self.mu] @ y[: self.mu])",
        ["tests/test_cmaes.py"],
    ),
    (
        "cmaes_step_size_update_sign",
        "robustvt/validation/cmaes.py",
        "(ps_norm / self.chi_n - 1))",
        "(1 - ps_norm / self.chi_n))",
        ["tests/test_cmaes.py"],
    ),
    (
        "cmaes_negative_weights_unscaled",
        "robustvt/validation/cmaes.py",
        'w * n / np.maximum(np.einsum("ij,ij->i", z, z), 1e-300)',
        "w",
        ["tests/test_cmaes.py"],
    ),
    (
        "cmaes_covariance_decay_forgets_the_weights",
        "robustvt/validation/cmaes.py",
        "self.cmu * w.sum()) * self.C",
        "self.cmu) * self.C",
        ["tests/test_cmaes.py"],
    ),
    (
        "cmaes_no_rank_one_update",
        "robustvt/validation/cmaes.py",
        "+ self.c1 * np.outer(self.pc, self.pc)",
        "+ 0.0 * np.outer(self.pc, self.pc)",
        ["tests/test_cmaes.py"],
    ),
    (
        "cmaes_h_sigma_threshold",
        "robustvt/validation/cmaes.py",
        "< (1.4 + 2 / (n + 1)) * self.chi_n",
        "< (0.4 + 2 / (n + 1)) * self.chi_n",
        ["tests/test_cmaes.py"],
    ),
    (
        "reach_signed_image",
        "robustvt/model/simulation.py",
        "max(reach[i, 0], abs(xi)), max(reach[i, 1], abs(yi))",
        "max(reach[i, 0], xi), max(reach[i, 1], abs(yi))",
        [
            "tests/test_falsify.py::test_reach_is_the_farthest_recorded_image_and_skips_the_run_after_a_loss"
        ],
    ),
    (
        "c_norm_inf_norm",
        "robustvt/analysis/deficit.py",
        "return np.linalg.norm(self.c(alpha), axis=-1)",
        "return np.linalg.norm(self.c(alpha), ord=np.inf, axis=-1)",
        ["tests/test_planted.py::test_c_n_is_the_euclidean_norm_of_c"],
    ),
    (
        "design_skips_c_n_search",
        "robustvt/design/synthesis.py",
        "    if C_N > 0:  # the worst |c| is as hard to find as the worst ratio",
        "    if False:",
        ["tests/test_planted.py::test_the_design_searches_its_c_n_beyond_the_samples"],
    ),
    (
        "success_is_not_lost",
        "robustvt/validation/montecarlo.py",
        "return ~np.asarray(lost, bool) & (np.asarray(converged, bool) | (norm <= allowed))",
        "return ~np.asarray(lost, bool)",
        ["tests/test_planted.py::test_a_trial_that_is_not_lost_still_fails_outside_its_band"],
    ),
    (
        "lawless_cells_certified",
        "robustvt/validation/montecarlo.py",
        "applies=(not quantized) or cstudy.quantizer.law",
        "applies=True",
        ["tests/test_planted.py::test_a_cell_without_law_17_is_never_certified"],
    ),
    (
        "disagreements_suppressed",
        "robustvt/output/report.py",
        "if pred.certified and k < n:",
        "if False:",
        ["tests/test_planted.py::test_the_report_says_when_a_certified_cell_misses"],
    ),
    (
        "plant_ignores_true_wheel_base",
        "robustvt/model/simulation.py",
        "va, wa, wta = v, w * Dn / D, wt",
        "va, wa, wta = v, w, wt",
        [
            "tests/test_hostile.py::test_without_quantization_the_true_wheel_base_scales_the_turn_rate"
        ],
    ),
    (
        "guard_tests_sigma_only",
        "robustvt/model/controller.py",
        "ok = (np.abs(sig) >= sigma_min) & (np.asarray(dx) > 0) & np.all(np.isfinite(u), axis=-1)",
        "ok = np.abs(sig) >= sigma_min",
        ["tests/test_hostile.py::test_control_stops_where_det_b_vanishes_with_the_width"],
    ),
    (
        "peak_drops_nan",
        "robustvt/model/simulation.py",
        "if np.isnan(peak) or value <= peak:",
        "if value <= peak:",
        ["tests/test_hostile.py::test_a_peak_keeps_a_nan_and_simulate_refuses_non_finite_truth"],
    ),
    (
        "no_folder_lock",
        "robustvt/files.py",
        "fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)",
        "pass",
        [
            "tests/test_hostile.py::test_a_held_folder_is_refused_and_a_dead_holders_lock_is_taken_over"
        ],
    ),
    (
        "run_folder_check_by_prefix",
        "robustvt/pipeline.py",
        "        if text != study.text:",
        "        if not text.startswith(study.text):",
        ["tests/test_hostile.py::test_run_refuses_another_studys_folder_before_writing"],
    ),
    (
        "name_keeps_dots",
        "robustvt/study/schema.py",
        'safe = re.sub(r"[^A-Za-z0-9._-]", "_", name).lstrip(".")[:80]',
        'safe = re.sub(r"[^A-Za-z0-9._/-]", "_", name)[:80]',
        ["tests/test_hostile.py::test_a_study_name_is_one_folder_under_the_root"],
    ),
    (
        "lax_types",
        "robustvt/study/schema.py",
        "study = Study.model_validate_json(json.dumps(data), strict=True)",
        "study = Study.model_validate(data)",
        ["tests/test_hostile.py::test_bad_values_and_types_are_refused_by_field"],
    ),
    (
        "no_region_check_before_drawing",
        "robustvt/validation/montecarlo.py",
        "    _check_regions(study, grid)\n",
        "",
        [
            "tests/test_hostile.py::test_a_sweep_over_a_region_without_valid_states_stops_in_one_line"
        ],
    ),
    (
        "non_finite_json",
        "robustvt/files.py",
        "    check_finite(obj)\n    with atomic_path(path) as tmp:",
        "    with atomic_path(path) as tmp:",
        ["tests/test_hostile.py::test_a_non_finite_result_is_refused_by_name"],
    ),
    (
        "kernel_cache_ignores_sources",
        "robustvt/__init__.py",
        'digest.update(path.name.encode() + b"\\0" + path.read_bytes())',
        "pass",
        ["tests/test_install.py::test_an_edit_of_an_inlined_helper_recompiles_the_kernel"],
    ),
    (
        "silent_ctrl_c",
        "robustvt/cli.py",
        "    if code == 130:",
        "    if False:",
        ["tests/test_hostile.py::test_ctrl_c_says_what_is_whole_and_how_to_resume"],
    ),
    (
        "verdict_proves_at_the_threshold",
        "robustvt/results.py",
        "return self.C_M_upper is not None and self.C_M_upper < self.alpha_min",
        "return self.C_M_upper is not None and self.C_M_upper <= self.alpha_min",
        ["tests/test_results.py::test_a_verdict_is_proved_only_below_alpha_min_by_a_sound_bound"],
    ),
    (
        "proved_bound_outside_the_region_kept",
        "robustvt/results.py",
        "            return None  # a bound outside the region proves nothing",
        "            return bound",
        ["tests/test_results.py::test_a_verdict_is_proved_only_below_alpha_min_by_a_sound_bound"],
    ),
    (
        "cell_proved_without_a_proved_bound",
        "robustvt/results.py",
        'proved = bool(applies and v.status == "proved" and v.ultimate_bound_proved is not None)',
        'proved = bool(applies and v.status == "proved")',
        [
            "tests/test_results.py::"
            "test_a_prediction_is_proved_only_when_its_bound_is_proved_inside_the_region"
        ],
    ),
    (
        "proved_cell_judged_by_the_found_bound",
        "robustvt/results.py",
        "return self.ultimate_bound_proved if self.proved else self.ultimate_bound",
        "return self.ultimate_bound",
        [
            "tests/test_results.py::"
            "test_a_prediction_is_proved_only_when_its_bound_is_proved_inside_the_region"
        ],
    ),
    (
        "truth_table_column_off_by_one",
        "robustvt/model/quantities.py",
        "    return table_layout()[name].start",
        "    return table_layout()[name].start + (name == 'width_rel')",
        ["tests/test_quantities.py::test_the_truth_table_layout_is_the_registry_order"],
    ),
    (
        "unknown_quantity_accepted",
        "robustvt/study/schema.py",
        "            if name not in quantities.REGISTRY:",
        "            if False:",
        ["tests/test_quantities.py::test_a_study_refuses_a_quantity_the_registry_lacks"],
    ),
    (
        "bugs_pass_for_bad_input",
        "robustvt/cli.py",
        "    except InputError as exc:  # bad input; any other exception is a bug",
        "    except ValueError as exc:  # bad input; any other exception is a bug",
        ["tests/test_errors.py::test_an_unexpected_error_shows_its_traceback_and_exits_1"],
    ),
    (
        "enclosure_c_forgets_the_delay_columns",
        "robustvt/analysis/bounds.py",
        "            for j in range(0 if delayed else 2, 3):",
        "            for j in range(2, 3):",
        [
            "tests/test_bounds.py::"
            "test_the_enclosure_contains_the_float_values_at_random_points_of_random_boxes"
        ],
    ),
    (
        "enclosure_controller_at_the_undelayed_y",
        "robustvt/analysis/bounds.py",
        "        xm, ym = iv.add(X[0], dX0), iv.add(X[1], dX1)",
        "        xm, ym = iv.add(X[0], dX0), X[1]",
        [
            "tests/test_bounds.py::"
            "test_the_enclosure_contains_the_float_values_at_random_points_of_random_boxes"
        ],
    ),
    (
        "rate_delay_term_sign",
        "robustvt/analysis/bounds.py",
        "        rate = iv.sub(rate, iv.mul(ki, dX[i]))",
        "        rate = iv.add(rate, iv.mul(ki, dX[i]))",
        ["tests/test_bounds.py::test_the_rate_enclosures_contain_the_image_rate_hypothesis"],
    ),
    (
        "rate_share_with_the_controllers_B",
        "robustvt/analysis/bounds.py",
        "share = iv.mul(iv.absolute(Bt[3 * i + j]), iv.const(geom[8 + j], m))",
        "share = iv.mul(iv.absolute(h[3 * i + j]), iv.const(geom[8 + j], m))",
        ["tests/test_bounds.py::test_the_rate_enclosures_contain_the_image_rate_hypothesis"],
    ),
    (
        "mean_value_skips_the_last_coordinate",
        "robustvt/analysis/bounds.py",
        "        if hi[j] > lo[j]:\n            w_lo = iv._dn(",
        "        if hi[j] > lo[j] and j < lo.shape[0] - 1:\n            w_lo = iv._dn(",
        [
            "tests/test_bounds.py::test_each_coordinate_alone_bounds_a_dense_sample_of_its_slice",
        ],
    ),
    (
        "baumann_centre_off_the_box",
        "robustvt/analysis/bounds.py",
        "            c[j] = min(max((g_hi * hi[j] - g_lo * lo[j]) / (g_hi - g_lo), lo[j]), hi[j])",
        "            c[j] = (g_hi * hi[j] - g_lo * lo[j]) / (g_hi - g_lo) + 0.5 * (hi[j] - lo[j])",
        [
            "tests/test_bounds.py::test_baumanns_centre_minimises_the_mean_value_forms_linear_term",
            "tests/test_bounds.py::test_enclosures_contain_the_exact_values",
        ],
    ),
    (
        "theta_fixed_for_a_moving_target",
        "robustvt/analysis/bounds.py",
        '        moves = target.motion != "static" or any(',
        "        moves = any(",
        ["tests/test_bounds.py::test_theta_is_a_coordinate_exactly_where_it_changes_the_value"],
    ),
    (
        "scaled_drops_the_absolute_error",
        "robustvt/analysis/bounds.py",
        "    return _plus(x, k_abs, zlo, zhi, coord, constv, m)",
        "    return x",
        ["tests/test_bounds.py::test_enclosures_contain_the_exact_values"],
    ),
    (
        "a_moving_target_taken_at_rest",
        "robustvt/analysis/bounds.py",
        "    if iv.is_zero(vx) and iv.is_zero(vy) and iv.is_zero(vz):",
        "    if iv.is_zero(vy):",
        ["tests/test_bounds.py::test_enclosures_contain_the_exact_values"],
    ),
    (
        "quadratic_form_takes_m_symmetric",
        "robustvt/analysis/bounds.py",
        "iv.mul(iv.add(M[3 * i + j], M[3 * j + i]), iv.mul(n[i], n[j]))",
        "iv.mul(iv.add(M[3 * i + j], M[3 * i + j]), iv.mul(n[i], n[j]))",
        ["tests/test_bounds.py::test_enclosures_contain_the_exact_values"],
    ),
    (
        "rate_proved_by_the_values_found",
        "robustvt/analysis/latency.py",
        "        proved = bool(np.all(upper < trial))",
        "        proved = bool(np.all(lower < trial))",
        [
            "tests/test_latency.py::"
            "test_the_rate_is_proved_self_consistent_and_bounds_what_sampling_finds"
        ],
    ),
]


def _copy(dest: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", ".pytest_cache")
    for name in ("robustvt", "tests", "studies", "notebooks", "docs"):
        if (ROOT / name).exists():
            shutil.copytree(ROOT / name, dest / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, dest / name)


def run(mutant, verbose=False) -> str:
    """'caught', 'missed' or 'stale' (the original text is not there exactly once)."""
    name, file, old, new, tests = mutant
    with tempfile.TemporaryDirectory(prefix=f"mutant-{name}-") as tmp:
        tmp = Path(tmp)
        _copy(tmp)
        path = tmp / file
        text = path.read_text()
        if text.count(old) != 1:
            return "stale"
        path.write_text(text.replace(old, new))
        env = {**os.environ, "PYTHONPATH": str(tmp), "MPLBACKEND": "Agg"}
        env.pop("NUMBA_CACHE_DIR", None)  # the copy's own, keyed on its sources
        env["XDG_CACHE_HOME"] = str(tmp / ".cache")
        command = [
            sys.executable,
            "-m",
            "pytest",
            "-x",
            "-q",
            "-n",
            "0",
            "-p",
            "no:cacheprovider",
            *tests,
        ]
        result = subprocess.run(command, cwd=tmp, env=env, capture_output=True, text=True)
        if verbose:
            print(result.stdout[-2000:])
        if result.returncode == 0:
            return "missed"
        if result.returncode in (1,):  # tests failed: caught
            return "caught"
        return f"error (pytest exit {result.returncode})"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-k", default="", help="only mutants whose name contains this")
    parser.add_argument("--list", action="store_true", help="list the mutants and stop")
    parser.add_argument("-v", "--verbose", action="store_true")
    args = parser.parse_args(argv)
    chosen = [m for m in MUTANTS if args.k in m[0]]
    if args.list:
        for m in chosen:
            print(f"{m[0]:32s} {m[1]}")
        return 0
    caught = 0
    for mutant in chosen:
        start = time.perf_counter()
        outcome = run(mutant, args.verbose)
        caught += outcome == "caught"
        print(f"{mutant[0]:32s} {outcome:8s} {time.perf_counter() - start:6.1f} s", flush=True)
    print(f"caught {caught}/{len(chosen)} planted")
    return 0 if caught == len(chosen) else 1


if __name__ == "__main__":
    sys.exit(main())
