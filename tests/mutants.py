"""Plant known bugs, one at a time, in a temporary copy, and check that the tests catch them.

    python tests/mutants.py            # every mutant; prints caught/planted
    python tests/mutants.py -k c_norm  # those whose name contains c_norm
    python tests/mutants.py --list
    python tests/mutants.py --stop 64 & python tests/mutants.py --start 64  # both cores

Each mutant replaces one exact piece of source text (it must occur exactly
once, or the mutant is reported stale) and names the tests that should fail.
A mutant is caught when those tests fail. The copy is made at one place, with
one kernel cache for all: robustvt keys its numba cache on a hash of the files
its kernels come from, so a mutant of those compiles its own kernels and
nothing of it survives it, while a mutant above them (the CLI, the stages)
reuses the kernels compiled from the unchanged files. Not part of the test
suite: it runs the chosen tests once per mutant.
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
        "following_turn_rate_sign",
        "robustvt/analysis/enclosures.py",
        "n2 = iv.add(iv.mul(along, n2), iv.mul(iv.mul(d, fy), q))",
        "n2 = iv.sub(iv.mul(along, n2), iv.mul(iv.mul(d, fy), q))",
        [
            "tests/test_bounds.py::test_the_command_that_follows_the_target_in_closed_form_is_adj_z_over_det"
        ],
    ),
    (
        "following_speed_q_term_f_x",
        "robustvt/analysis/enclosures.py",
        "n1 = iv.sub(iv.mul(along, T), iv.mul(iv.mul(Wfy, q), x))",
        "n1 = iv.sub(iv.mul(along, T), iv.mul(iv.mul(Wfx, q), x))",
        [
            "tests/test_bounds.py::test_the_command_that_follows_the_target_in_closed_form_is_adj_z_over_det"
        ],
    ),
    (
        "following_tilt_cos_for_sin",
        "robustvt/analysis/enclosures.py",
        "iv.sub(n3, iv.mul(iv.mul(fy, s), x3))",
        "iv.sub(n3, iv.mul(iv.mul(fy, c), x3))",
        [
            "tests/test_bounds.py::test_the_command_that_follows_the_target_in_closed_form_is_adj_z_over_det"
        ],
    ),
    (
        "following_xbar_2_read_as_xbar_1",
        "robustvt/analysis/enclosures.py",
        "T = iv.add(T, iv.sub(iv.mul(iv.mul(d, dy), x2),",
        "T = iv.add(T, iv.sub(iv.mul(iv.mul(d, dy), x1),",
        [
            "tests/test_bounds.py::test_the_command_that_follows_the_target_in_closed_form_is_adj_z_over_det"
        ],
    ),
    (
        "following_quartic_f_x_for_f_y",
        "robustvt/analysis/enclosures.py",
        "iv.sqr(iv.mul(fy, x)))",
        "iv.sqr(iv.mul(fx, x)))",
        [
            "tests/test_bounds.py::test_the_command_that_follows_the_target_in_closed_form_is_adj_z_over_det"
        ],
    ),
    (
        "following_drops_the_width_errors_command",
        "robustvt/analysis/enclosures.py",
        "u = [iv.add(u[0], u_dX[0]), iv.add(u[1], u_dX[1]), iv.add(u[2], u_dX[2])]",
        "u = [u[0], u[1], u[2]]",
        ["tests/test_bounds.py::test_c_as_differences_is_the_same_c_and_narrower"],
    ),
    (
        "run_says_proved_without_the_ultimate_bound_inside",
        "robustvt/pipeline.py",
        'proved = v.status == "proved" and ultimate_reach(v) == "proved"',
        'proved = v.status == "proved"',
        [
            "tests/test_budget.py::"
            "test_gains_whose_ultimate_bound_is_not_proved_inside_are_not_proved"
        ],
    ),
    (
        "run_redesigns_only_after_a_proof",
        "robustvt/pipeline.py",
        "found_bound = made.check.ultimate_bound(min(made.gains))",
        "found_bound = None",
        ["tests/test_budget.py::test_the_run_goes_on_with_the_design_that_brings_the_bound_inside"],
    ),
    (
        "run_never_redesigns_after_a_proof",
        "robustvt/pipeline.py",
        "found.verdict.ultimate_bound)) is not None:",
        "None)) is not None:",
        ["tests/test_budget.py::test_the_run_goes_on_with_the_design_that_brings_the_bound_inside"],
    ),
    (
        "remedy_adopted_though_the_bound_found_is_inside",
        "robustvt/design/synthesis.py",
        "return bound is not None and bound > 0 and bound >= inner_radius(Space(study))",
        "return bound is not None and bound > 0",
        ["tests/test_budget.py::test_the_run_goes_on_with_the_design_that_brings_the_bound_inside"],
    ),
    (
        "norm_bound_takes_each_components_least",
        "robustvt/analysis/enclosures.py",
        "        r = max(abs(a), abs(b))\n        upper = iv._up(upper + iv._up_u(r * r))",
        "        r = min(abs(a), abs(b))\n        upper = iv._up(upper + iv._up_u(r * r))",
        [
            "tests/test_bounds.py::test_the_norm_bound_takes_each_components_range_apart",
            "tests/test_bounds.py::test_enclosures_contain_the_exact_values",
        ],
    ),
    (
        "norm_bound_sums_the_components_unsquared",
        "robustvt/analysis/enclosures.py",
        "upper = iv._up(upper + iv._up_u(r * r))",
        "upper = iv._up(upper + r)",
        ["tests/test_bounds.py::test_the_norm_bound_takes_each_components_range_apart"],
    ),
    (
        "per_step_out_of_reach_worded_as_the_band_found",
        "robustvt/output/text/scope.py",
        'if reason == "band beyond reach" and sampled.method == "per-step":',
        'if reason == "band beyond reach" and sampled.method == "per-instant":',
        ["tests/test_sampled.py::test_a_sampled_verdict_says_why_in_the_text_layer"],
    ),
    (
        "upper_bound_written_to_the_nearest",
        "robustvt/output/text/numbers.py",
        "rounding=decimal.ROUND_CEILING",
        "rounding=decimal.ROUND_HALF_EVEN",
        ["tests/test_report.py::test_an_upper_bound_is_written_rounded_up"],
    ),
    (
        "upper_bound_digits_blind_to_its_limit",
        "robustvt/output/text/numbers.py",
        "if below is None or x >= below or float(text) < below:",
        "if True:",
        ["tests/test_report.py::test_an_upper_bound_shows_the_digits_that_keep_it_below_its_limit"],
    ),
    (
        "prove_design_proves_gains_whose_bound_found_is_outside",
        "robustvt/design/synthesis.py",
        "        if early is not None and round_ < rounds:",
        "        if False:",
        [
            "tests/test_synthesis.py::test_prove_design_goes_on_with_the_design_that_brings_the_bound_inside"
        ],
    ),
    (
        "outside_found_inside_the_ball",
        "robustvt/design/synthesis.py",
        "and bound >= inner_radius(Space(study))",
        "and bound >= 10 * inner_radius(Space(study))",
        [
            "tests/test_synthesis.py::test_prove_design_goes_on_with_the_design_that_brings_the_bound_inside"
        ],
    ),
    (
        "cn_trig_difference_about_the_wrong_midpoint",
        "robustvt/analysis/enclosures.py",
        "    mid = iv.sub(x, half)\n",
        "    mid = iv.add(x, half)\n",
        ["tests/test_bounds.py::test_c_as_differences_is_the_same_c_and_narrower"],
    ),
    (
        "cn_quotient_difference_sign",
        "robustvt/analysis/enclosures.py",
        "    return iv.sub(iv.div(da, b), iv.div(iv.mul(ah, db), iv.mul(b, bh)))\n",
        "    return iv.add(iv.div(da, b), iv.div(iv.mul(ah, db), iv.mul(b, bh)))\n",
        ["tests/test_bounds.py::test_c_as_differences_is_the_same_c_and_narrower"],
    ),
    (
        "cn_product_difference_factors_swapped",
        "robustvt/analysis/enclosures.py",
        "    return iv.add(iv.mul(da, b), iv.mul(ah, db))\n",
        "    return iv.add(iv.mul(da, ah), iv.mul(b, db))\n",
        ["tests/test_bounds.py::test_c_as_differences_is_the_same_c_and_narrower"],
    ),
    (
        "cn_parameter_error_without_its_nominal",
        "robustvt/analysis/enclosures.py",
        "        d = iv.mul(iv.const(nominal, m), _slot(k, zlo, zhi, coord, constv, m))\n",
        "        d = _slot(k, zlo, zhi, coord, constv, m)\n",
        ["tests/test_bounds.py::test_c_as_differences_is_the_same_c_and_narrower"],
    ),
    (
        "cn_heading_error_of_gamma_sign",
        "robustvt/analysis/enclosures.py",
        "            head,  # gamma = gamma^ + heading_bias\n",
        "            iv.neg(head),  # gamma = gamma^ + heading_bias\n",
        ["tests/test_bounds.py::test_c_as_differences_is_the_same_c_and_narrower"],
    ),
    (
        "cn_velocity_error_y_sign_in_along",
        "robustvt/analysis/enclosures.py",
        "    d_along = iv.sub(_product_difference(d_c, p, c_h, d_p), iv.mul(dV[1], s_h))\n",
        "    d_along = iv.add(_product_difference(d_c, p, c_h, d_p), iv.mul(dV[1], s_h))\n",
        ["tests/test_bounds.py::test_c_as_differences_is_the_same_c_and_narrower"],
    ),
    (
        "cn_feed_forward_adjugate_transposed",
        "robustvt/analysis/enclosures.py",
        "        s = iv.add(iv.mul(adj[3 * k], z[0]), iv.mul(adj[3 * k + 1], z[1]))\n",
        "        s = iv.add(iv.mul(adj[k], z[0]), iv.mul(adj[k + 3], z[1]))\n",
        ["tests/test_bounds.py::test_c_as_differences_is_the_same_c_and_narrower"],
    ),
    (
        "cn_turn_column_without_the_robot_width_error",
        "robustvt/analysis/enclosures.py",
        "            e = iv.sub(iv.mul(e, tau), iv.div(iv.mul(b[k], d_D), D))\n",
        "            e = iv.mul(e, tau)\n",
        [
            "tests/test_bounds.py::test_the_mismatch_as_differences_is_the_same_E_and_narrower",
            "tests/test_bounds.py::test_c_as_differences_is_the_same_c_and_narrower",
        ],
    ),
    (
        "cn_b12_difference_without_the_focal_error",
        "robustvt/analysis/enclosures.py",
        "    d_Q = iv.add(_quotient_difference(d_x2, fx, iv.sqr(xm), fxn, d_fx), d_fx)\n",
        "    d_Q = _quotient_difference(d_x2, fx, iv.sqr(xm), fxn, d_fx)\n",
        [
            "tests/test_bounds.py::test_the_mismatch_as_differences_is_the_same_E_and_narrower",
            "tests/test_bounds.py::test_c_as_differences_is_the_same_c_and_narrower",
        ],
    ),
    (
        "cn_c_without_the_measurement_error_term",
        "robustvt/analysis/enclosures.py",
        "            ci = iv.add(ci, iv.mul(k[i], dX[i]))\n",
        "            ci = iv.add(ci, iv.mul(k[i], iv.const(0.0, m)))\n",
        ["tests/test_bounds.py::test_c_as_differences_is_the_same_c_and_narrower"],
    ),
    (
        "run_design_stops_at_an_undecided_proof",
        "robustvt/pipeline.py",
        "            grown = _margin_next(study, margin, found)\n",
        "            grown = None\n",
        ["tests/test_budget.py::test_the_run_designs_again_at_the_margin_an_undecided_proof_needs"],
    ),
    (
        "run_margin_blind_to_the_proofs_bound",
        "robustvt/pipeline.py",
        "    grown = next_margin(margin, found.verdict.alpha_min, upper)\n",
        "    grown = margin + 0.05\n",
        ["tests/test_budget.py::test_the_run_designs_again_at_the_margin_an_undecided_proof_needs"],
    ),
    (
        "run_margin_infeasible_drops_the_design",
        "robustvt/pipeline.py",
        "            if margin == 0:\n                stage.note(words.infeasible_note(exc))",
        "            if True:\n                stage.note(words.infeasible_note(exc))",
        ["tests/test_budget.py::test_the_run_designs_again_at_the_margin_an_undecided_proof_needs"],
    ),
    (
        "kernels_counted_in_the_budget",
        "robustvt/pipeline.py",
        "                self.start += st.elapsed()\n",
        "                pass\n",
        ["tests/test_budget.py::test_loading_the_kernels_is_not_counted_in_the_budget"],
    ),
    (
        "loop_given_readonly_views",
        "robustvt/model/simulation.py",
        '    world = _World(*(np.require(a, requirements=("C", "W")) for a in world))\n',
        "",
        ["tests/test_simulation.py::test_one_build_of_the_loop_serves_one_trial_and_many"],
    ),
    (
        "second_process_imports_the_working_folders_robustvt",
        "robustvt/pipeline.py",
        '[sys.executable, "-P", "-c", code]',
        '[sys.executable, "-c", code]',
        [
            "tests/test_budget.py::test_the_second_process_imports_this_robustvt_not_the_working_folders"
        ],
    ),
    (
        "prove_design_stops_at_the_remedy",
        "robustvt/design/synthesis.py",
        "if not _remedy_reaches(remedy) or round_ == rounds:",
        "if True:",
        [
            "tests/test_synthesis.py::test_prove_design_goes_on_with_the_design_that_brings_the_bound_inside"
        ],
    ),
    (
        "remedy_reaches_at_the_radius",
        "robustvt/design/synthesis.py",
        'remedy["bound"] < remedy["radius"])',
        'remedy["bound"] <= 2 * remedy["radius"])',
        ["tests/test_synthesis.py::test_the_remedy_goes_on_only_where_its_bound_found_is_inside"],
    ),
    (
        "check_ultimate_bound_over_alpha_min_alone",
        "robustvt/results.py",
        "return self.C_N / (alpha_min - self.C_M) if self.C_N > 0 else 0.0",
        "return self.C_N / alpha_min if self.C_N > 0 else 0.0",
        [
            "tests/test_synthesis.py::test_the_checks_ultimate_bound_is_c_n_over_the_room_left_by_c_m"
        ],
    ),
    (
        "gaps_asked_for_get_half_of_the_limit",
        "robustvt/analysis/constants.py",
        "share = 0.5 if sampled and cfg.decide else 1.0",
        "share = 0.5 if sampled else 1.0",
        ["tests/test_sampled.py::test_the_gaps_asked_for_take_the_limit_before_the_sampled_proof"],
    ),
    (
        "decision_runs_the_fewest_boxes_first",
        "robustvt/analysis/bounds.py",
        "    return min(need, key=cost)\n",
        "    return min(need, key=lambda k: searches[k].boxes)\n",
        [
            "tests/test_bounds.py::test_the_decision_spends_its_budget_on_the_verdict_that_closes_first"
        ],
    ),
    (
        "boxes_to_decide_without_the_power",
        "robustvt/analysis/bounds.py",
        "np.log(g2 / gap_needed) / p,",
        "np.log(g2 / gap_needed),",
        ["tests/test_bounds.py::test_boxes_to_decide_extrapolates_the_gap_over_the_last_doubling"],
    ),
    (
        "boxes_to_decide_fits_from_the_first_mark",
        "robustvt/analysis/bounds.py",
        "    b1, g1 = earlier[-1]\n",
        "    b1, g1 = earlier[0]\n",
        ["tests/test_bounds.py::test_boxes_to_decide_extrapolates_the_gap_over_the_last_doubling"],
    ),
    (
        "rate_proof_keeps_a_share_for_the_rounds_to_come",
        "robustvt/analysis/latency.py",
        "max(time_limit - (round_start - start), 0.0)\n",
        "max(time_limit - (round_start - start), 0.0) / rounds\n",
        ["tests/test_latency.py::test_the_rate_proof_gives_its_first_round_all_of_its_time"],
    ),
    (
        "decision_boxes_as_the_pool_less_what_is_left",
        "robustvt/analysis/bounds.py",
        '"boxes": spent()}',
        '"boxes": pool - left()[0]}',
        ["tests/test_bounds.py::test_a_decision_by_time_alone_counts_its_boxes"],
    ),
    (
        "a_run_resumes_a_sweep_of_another_size",
        "robustvt/pipeline.py",
        "    if holds_another_sweep(swept, folder):\n",
        "    if False:\n",
        [
            "tests/test_sweep_folder.py::test_a_run_makes_its_sweep_again_where_an_earlier_run_made_it_of_another_size"
        ],
    ),
    (
        "panel_margins_without_room_for_the_titles",
        "robustvt/output/plots.py",
        'title = m["title"] + m["title_line"] * title_lines',
        'title = m["title"] + m["title_line"]',
        ["tests/test_figures.py::test_no_text_of_an_envelope_panel_overlaps_another_panel"],
    ),
    (
        "panel_margins_spacing_as_a_part_of_the_figure",
        "robustvt/output/plots.py",
        "hspace=title / panel,",
        "hspace=title / height,",
        ["tests/test_figures.py::test_no_text_of_an_envelope_panel_overlaps_another_panel"],
    ),
    (
        "save_measures_the_box_before_the_layout",
        "robustvt/output/plots.py",
        '        engine.execute(fig)\n        fig.set_layout_engine("none")\n',
        "        pass\n",
        ["tests/test_figures.py::test_a_saved_figure_keeps_all_of_its_laid_out_box"],
    ),
    (
        "envelopes_without_the_shared_limits",
        "robustvt/output/plots.py",
        "        ax.set_ylim(y[:, 0].min(), y[:, 1].max())\n",
        "",
        ["tests/test_figures.py::test_the_envelopes_share_their_limits"],
    ),
    (
        "a_proof_stopped_by_its_boxes_reads_as_timed_out",
        "robustvt/pipeline.py",
        'timed = limit is not None and proof["seconds"] >= TIMED_OUT * limit',
        "timed = limit is not None",
        ["tests/test_budget.py::test_a_proof_stopped_by_its_boxes_does_not_say_its_share_cut_it"],
    ),
    (
        "sampled_proof_takes_the_whole_limit_again",
        "robustvt/analysis/constants.py",
        'found["sampled"] = _sampled(given, alpha, _left(cfg, started), proof_progress)',
        'found["sampled"] = _sampled(given, alpha, cfg, proof_progress)',
        [
            "tests/test_sampled.py::test_the_sampled_proof_takes_what_the_constants_proof_leaves_of_the_limit"
        ],
    ),
    (
        "constants_proof_takes_the_sampled_proofs_half",
        "robustvt/analysis/constants.py",
        "share = 0.5 if sampled and cfg.decide else 1.0",
        "share = 1.0",
        [
            "tests/test_sampled.py::test_the_sampled_proof_takes_what_the_constants_proof_leaves_of_the_limit"
        ],
    ),
    (
        "cm_keeps_a_share_for_an_advice_never_run",
        "robustvt/cli.py",
        'advice = ["advice"] if ask.advice and not ask.gains_given else []',
        'advice = ["advice"]',
        ["tests/test_cli.py::test_cm_of_given_gains_keeps_no_share_for_the_advice"],
    ),
    (
        "kernels_stage_skips_the_sampled_proofs_kernel",
        "robustvt/pipeline.py",
        "sampled_proof.warm(study, alpha)",
        "pass",
        [
            "tests/test_budget.py::test_a_first_run_compiles_every_kernel_of_the_run_in_its_first_stage"
        ],
    ),
    (
        "second_process_makes_the_first_share",
        "robustvt/validation/montecarlo.py",
        "for values in distinct_predictions(study)[part::parts]:",
        "for values in distinct_predictions(study)[::parts]:",
        [
            "tests/test_sweep_folder.py::test_predictions_shared_with_a_second_process_give_the_same_summary"
        ],
    ),
    (
        "summary_makes_the_other_share_first",
        "robustvt/validation/montecarlo.py",
        "for values in distinct_predictions(study)[::parts]:",
        "for values in distinct_predictions(study)[1::parts]:",
        [
            "tests/test_sweep_folder.py::test_predictions_shared_with_a_second_process_give_the_same_summary"
        ],
    ),
    (
        "gev_logpdf_without_its_jacobian",
        "robustvt/analysis/statistics.py",
        "return -np.exp(log_t / c) + log_t / c - log_t",
        "return -np.exp(log_t / c) + log_t / c",
        ["tests/test_robustness.py::test_gev_fit_is_scipys_fit"],
    ),
    (
        "gev_start_by_the_skew_reversed",
        "robustvt/analysis/statistics.py",
        "c = 0.5 if ((x - mu) ** 3).mean() / m2**1.5 < 0 else -0.5",
        "c = 0.5 if ((x - mu) ** 3).mean() / m2**1.5 > 0 else -0.5",
        ["tests/test_robustness.py::test_gev_fit_is_scipys_fit"],
    ),
    (
        "gev_mean_of_the_wrong_sign",
        "robustvt/analysis/statistics.py",
        "mean = -math.expm1(math.lgamma(c + 1)) / c",
        "mean = math.expm1(math.lgamma(c + 1)) / c",
        ["tests/test_robustness.py::test_gev_fit_is_scipys_fit"],
    ),
    (
        "gev_likelihood_forgets_the_scale",
        "robustvt/analysis/statistics.py",
        "return -np.sum(logpdf[finite]) + penalty + len(x) * math.log(scale)",
        "return -np.sum(logpdf[finite]) + penalty",
        ["tests/test_robustness.py::test_gev_fit_is_scipys_fit"],
    ),
    (
        "search_gradient_reversed",
        "robustvt/analysis/search.py",
        "grad[both] = (fp[both] - fm[both]) / (step_p + step_m)[both]",
        "grad[both] = (fm[both] - fp[both]) / (step_p + step_m)[both]",
        ["tests/test_search.py::test_a_climb_alone_is_scipys_l_bfgs_b"],
    ),
    (
        "search_backward_rows_forward",
        "robustvt/analysis/search.py",
        "minus = np.clip(U[:, None, :] - eye, 0, 1)",
        "minus = np.clip(U[:, None, :] + eye, 0, 1)",
        ["tests/test_search.py::test_a_climb_alone_is_scipys_l_bfgs_b"],
    ),
    (
        "search_climb_keeps_the_worst",
        "robustvt/analysis/search.py",
        "if f0 * self.scale > self.best_f:",
        "if f0 * self.scale < self.best_f:",
        ["tests/test_search.py::test_a_climb_alone_is_scipys_l_bfgs_b"],
    ),
    (
        "search_evolution_keeps_worse_trials",
        "robustvt/analysis/search.py",
        "better = energy < self.energy",
        "better = energy > self.energy",
        ["tests/test_search.py::test_the_evolution_keeps_its_best_and_beats_its_starts"],
    ),
    (
        "sweep_key_forgets_the_quantizer_with_latency",
        "robustvt/validation/montecarlo.py",
        'ignored |= {"quantizer": (), "robot": ("dropout", "hold")}',
        "pass",
        ["tests/test_search.py::test_with_latency_the_quantizer_is_part_of_the_analysis"],
    ),
    (
        "sampled_q_forgets_the_law_sign",
        "robustvt/analysis/sampled.py",
        "term = _positive(iv.sub(iv.absolute(iv.sub(Gj, gj)), iv.absolute(gj)))",
        "term = _positive(iv.absolute(iv.sub(Gj, gj)))",
        ["tests/test_sampled.py::test_q_enclosure_contains_the_40_digit_value"],
    ),
    (
        "sampled_h_halves_the_chatter",
        "robustvt/analysis/sampled.py",
        "half_t = iv.const(0.5 * geom[11], m)",
        "half_t = iv.const(0.25 * geom[11], m)",
        ["tests/test_sampled.py::test_h_enclosure_and_float_reference_against_40_digits"],
    ),
    (
        "sampled_h_lets_the_law_push_the_wrong_way",
        "robustvt/analysis/sampled.py",
        "allowed_up[j] = gj[1, 0] >= 0.0",
        "allowed_up[j] = gj[1, 0] <= 0.0",
        ["tests/test_sampled.py::test_h_enclosure_and_float_reference_against_40_digits"],
    ),
    (
        "sampled_h_reference_flips_the_law_sign",
        "robustvt/analysis/sampled.py",
        "allowed = np.all((g == 0) | (np.sign(g) == sign), axis=1)",
        "allowed = np.all((g == 0) | (np.sign(g) == -sign), axis=1)",
        ["tests/test_sampled.py::test_h_enclosure_and_float_reference_against_40_digits"],
    ),
    (
        "sampled_remainder_forgets_the_error_times_the_acceleration",
        "robustvt/analysis/sampled.py",
        "return iv._up_u(0.5 * T * iv._up_u(inner + iv._up_u(Xe * J)))",
        "return iv._up_u(0.5 * T * inner)",
        ["tests/test_sampled.py::test_the_remainder_bounds_the_motion_within_a_period"],
    ),
    (
        "sampled_q_turns_the_wrong_column",
        "robustvt/analysis/sampled.py",
        "Bt.append(iv.mul(e, turn) if k % 3 == 1 else e)",
        "Bt.append(iv.mul(e, turn) if k % 3 == 0 else e)",
        ["tests/test_sampled.py::test_q_enclosure_contains_the_40_digit_value"],
    ),
    (
        "guard_band_lower_end_at_the_bottom_tilt",
        "robustvt/analysis/region.py",
        "lower = fy * (np.cos(b) - smin) / np.sin(b)",
        "lower = fy * (np.cos(a) - smin) / np.sin(a)",
        ["tests/test_sampled.py::test_guard_band_is_the_union_of_the_slabs"],
    ),
    (
        "guard_distance_without_the_slope",
        "robustvt/analysis/region.py",
        "return float(dist / slope * (1.0 - 1e-9))",
        "return float(dist * (1.0 - 1e-9))",
        ["tests/test_sampled.py::test_no_state_of_the_ball_is_stopped_and_just_outside_one_is"],
    ),
    (
        "inner_radius_ignores_the_guard",
        "robustvt/analysis/region.py",
        "return min(room, guard_distance(space)) if guard else room",
        "return room",
        ["tests/test_sampled.py::test_the_issue_counterexample_lies_outside_the_ball"],
    ),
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
        [
            "tests/test_budget.py::test_the_budget_shares_by_weight_and_passes_on_what_a_stage_leaves"
        ],
    ),
    (
        "advice_calls_refuted_gains_found",
        "robustvt/output/text/advice.py",
        'if v.evidence == "refuted":\n        return (',
        'if v.evidence == "refuted!":\n        return (',
        ["tests/test_budget.py::test_the_advice_never_says_passes_of_gains_a_stage_refuted"],
    ),
    (
        "checks_gains_take_zero",
        "robustvt/checks.py",
        "if not np.all((alpha > 0) & (alpha <= MAX_GAIN)):",
        "if not np.all((alpha >= 0) & (alpha <= MAX_GAIN)):",
        ["tests/test_checks.py::test_gains_are_three_finite_positive_numbers"],
    ),
    (
        "checks_counts_take_fractions",
        "robustvt/checks.py",
        "ok = float(value).is_integer()",
        "ok = True",
        ["tests/test_checks.py::test_a_count_is_a_whole_number_in_range"],
    ),
    (
        "checks_lowers_take_any_key",
        "robustvt/checks.py",
        "        if key not in known:",
        "        if False:",
        [
            "tests/test_checks.py::test_named_values_refuse_unknown_keys_and_nan_and_keep_minus_infinity"
        ],
    ),
    (
        "simulate_reads_two_set_point_entries",
        "robustvt/model/simulation.py",
        'checks.array(args["Xbar"], "Xbar", shape=(3,))',
        'checks.array(args["Xbar"], "Xbar")',
        ["tests/test_checks.py::test_the_two_reads_past_an_array_are_refused"],
    ),
    (
        "simulate_guard_takes_negative",
        "robustvt/model/simulation.py",
        'checks.finite(args["sigma_min"], "sigma_min", low=0, high=1, open_high=True)',
        'checks.finite(args["sigma_min"], "sigma_min", low=-1e300, high=1, open_high=True)',
        ["tests/test_checks.py::test_the_two_reads_past_an_array_are_refused"],
    ),
    (
        "ranking_ties_kept_by_value",
        "robustvt/design/advice.py",
        "> rtol * max(abs(group[0][key]), 1e-300)",
        "> 0.0 * max(abs(group[0][key]), 1e-300)",
        ["tests/test_golden.py::test_rankings_break_ties_by_name"],
    ),
    (
        "resume_ignores_the_code",
        "robustvt/validation/montecarlo.py",
        "    if recorded == code() and not stale:",
        "    if True:",
        ["tests/test_sweep_folder.py::test_a_folder_left_half_rerun_is_still_refused"],
    ),
    (
        "temporaries_left_in_the_folder",
        "robustvt/files.py",
        "        remove_temporaries(folder)\n",
        "        pass\n",
        ["tests/test_sweep_folder.py::test_temporaries_a_kill_left_are_gone_after_the_resume"],
    ),
    (
        "full_disk_names_the_temporary",
        "robustvt/files.py",
        "raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc",
        "raise",
        ["tests/test_sweep_folder.py::test_a_full_disk_names_the_file"],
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
        "max(reach_x, abs(xi)), max(reach_y, abs(yi))",
        "max(reach_x, xi), max(reach_y, abs(yi))",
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
        "    if C_N > 0:\n",
        "    if False:\n",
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
        "applies = bool((not quantized) or cstudy.quantizer.law)",
        "applies = True",
        ["tests/test_planted.py::test_a_cell_without_law_17_is_never_certified"],
    ),
    (
        "disagreements_suppressed",
        "robustvt/output/text/run.py",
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
        'digest.update(path.encode() + b"\\0" + sources[path])',
        "pass",
        ["tests/test_install.py::test_an_edit_of_an_inlined_helper_recompiles_the_kernel"],
    ),
    (
        "kernel_key_misses_imported_submodules",
        "robustvt/__init__.py",
        'words = (grouped or names).decode().replace(",", " ").split()',
        "words = []",
        ["tests/test_install.py::test_the_kernels_key_follows_a_submodule_imported_by_name"],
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
        "robustvt/analysis/enclosures.py",
        "        for j in range(0 if delayed else 2, 3):",
        "        for j in range(2, 3):",
        [
            "tests/test_bounds.py::"
            "test_the_enclosure_contains_the_float_values_at_random_points_of_random_boxes"
        ],
    ),
    (
        "enclosure_controller_at_the_undelayed_y",
        "robustvt/analysis/enclosures.py",
        "        xm, ym = iv.add(X[0], dX0), iv.add(X[1], dX1)",
        "        xm, ym = iv.add(X[0], dX0), X[1]",
        [
            "tests/test_bounds.py::"
            "test_the_enclosure_contains_the_float_values_at_random_points_of_random_boxes"
        ],
    ),
    (
        "rate_delay_term_sign",
        "robustvt/analysis/enclosures.py",
        "    rate = iv.sub(rate, iv.mul(ki, dX[i]))",
        "    rate = iv.add(rate, iv.mul(ki, dX[i]))",
        ["tests/test_bounds.py::test_the_rate_enclosures_contain_the_image_rate_hypothesis"],
    ),
    (
        "rate_share_with_the_controllers_B",
        "robustvt/analysis/enclosures.py",
        "share = iv.mul(iv.absolute(Bt[3 * i + j]), iv.const(geom[8 + j], m))",
        "share = iv.mul(iv.absolute(h[3 * i + j]), iv.const(geom[8 + j], m))",
        ["tests/test_bounds.py::test_the_rate_enclosures_contain_the_image_rate_hypothesis"],
    ),
    (
        "mean_value_skips_the_last_coordinate",
        "robustvt/analysis/enclosures.py",
        "        if hi[j] > lo[j]:\n            w_lo = iv._dn(",
        "        if hi[j] > lo[j] and j < lo.shape[0] - 1:\n            w_lo = iv._dn(",
        [
            "tests/test_bounds.py::test_each_coordinate_alone_bounds_a_dense_sample_of_its_slice",
        ],
    ),
    (
        "baumann_centre_off_the_box",
        "robustvt/analysis/enclosures.py",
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
        "robustvt/analysis/enclosures.py",
        "    return _plus(x, k_abs, zlo, zhi, coord, constv, m)",
        "    return x",
        ["tests/test_bounds.py::test_enclosures_contain_the_exact_values"],
    ),
    (
        "a_moving_target_taken_at_rest",
        "robustvt/analysis/enclosures.py",
        "    if iv.is_zero(vx) and iv.is_zero(vy) and iv.is_zero(vz):",
        "    if iv.is_zero(vy):",
        ["tests/test_bounds.py::test_enclosures_contain_the_exact_values"],
    ),
    (
        "quadratic_form_takes_m_symmetric",
        "robustvt/analysis/enclosures.py",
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
    # issue 25: the stated tolerance, the vacuous flag, the bound in plain sight, exports
    (
        "i25_vacuous_only_beyond_the_radius",
        "robustvt/validation/montecarlo.py",
        "self.band >= self.region_radius)",
        "self.band > self.region_radius)",
        [
            "tests/test_tolerance.py::test_the_allowance_is_the_stated_tolerance_else_proved_else_found_and_flags_vacuous"
        ],
    ),
    (
        "i25_stated_tolerance_ignored",
        "robustvt/validation/montecarlo.py",
        "    if sweep.tolerance is not None:\n",
        "    if False:\n",
        [
            "tests/test_tolerance.py::test_the_allowance_is_the_stated_tolerance_else_proved_else_found_and_flags_vacuous"
        ],
    ),
    (
        "i25_proved_bound_not_preferred",
        "robustvt/validation/montecarlo.py",
        "if prediction.proved and prediction.ultimate_bound_proved is not None:",
        "if False:",
        [
            "tests/test_tolerance.py::test_the_allowance_is_the_stated_tolerance_else_proved_else_found_and_flags_vacuous"
        ],
    ),
    (
        "i25_bound_inside_a_wider_region",
        "robustvt/results.py",
        "else bool(value < r)",
        "else bool(value < 10 * r)",
        ["tests/test_tolerance.py::test_the_ultimate_bound_says_its_status_and_the_region"],
    ),
    (
        "i25_gains_yaml_in_cm",
        "robustvt/output/interop.py",
        '"wheel_step": float(quantizer.wheel_step) * CM,',
        '"wheel_step": float(quantizer.wheel_step),',
        [
            "tests/test_tolerance.py::test_gains_yaml_is_in_si_units_with_the_loop_and_the_proof_status"
        ],
    ),
    (
        "i25_rate_proof_takes_the_whole_limit",
        "robustvt/analysis/constants.py",
        "time_limit=None if cfg.time_limit is None else 0.5 * cfg.time_limit,",
        "time_limit=cfg.time_limit,",
        ["tests/test_tolerance.py::test_the_time_limit_covers_the_rate_proof_too"],
    ),
    (
        "i25_falsify_without_its_lock",
        "robustvt/cli.py",
        "with _locked(out):  # before any search",
        "with contextlib.nullcontext():  # before any search",
        ["tests/test_locks.py::test_every_writing_command_is_refused_by_a_held_folder"],
    ),
    (
        "parks_boxes_above_the_threshold",
        "robustvt/analysis/bounds.py",
        "        below = self.pool.out[:, 0] < self.threshold",
        "        below = self.pool.out[:, 0] < self.threshold * 1.2",
        [
            "tests/test_bounds.py::test_a_search_parked_at_a_threshold_decides_and_then_tightens_soundly",
            "tests/test_bounds.py::test_decision_mode_and_gap_mode_agree_wherever_both_finish",
        ],
    ),
    (
        "decided_at_the_target_itself",
        "robustvt/analysis/bounds.py",
        "            if target is not None and (upper < target or best >= target):",
        "            if target is not None and (upper < target * 1.2 or best >= target):",
        [
            "tests/test_bounds.py::test_a_search_parked_at_a_threshold_decides_and_then_tightens_soundly",
            "tests/test_bounds.py::test_decision_mode_and_gap_mode_agree_wherever_both_finish",
        ],
    ),
    (
        "witness_at_the_midpoint_not_the_centre",
        "robustvt/analysis/bounds.py",
        "self.witness = (centre[i].copy(), face[i].copy())",
        "self.witness = (0.5 * (lo[i] + hi[i]), face[i].copy())",
        [
            "tests/test_bounds.py::test_the_witness_is_a_point_of_the_region_whose_exact_value_is_the_lower_bound"
        ],
    ),
    (
        "ultimate_threshold_without_the_radius",
        "robustvt/analysis/bounds.py",
        "    room = radius * (alpha_min - M.upper)",
        "    room = alpha_min - M.upper",
        ["tests/test_bounds.py::test_thresholds_follow_the_verdicts"],
    ),
    (
        "ultimate_c_norm_searched_though_found_at_its_threshold",
        "robustvt/analysis/bounds.py",
        "    if cn >= room:\n",
        "    if cn >= room + np.inf:\n",
        [
            "tests/test_bounds.py::test_thresholds_follow_the_verdicts",
            "tests/test_bounds.py::test_the_decision_loop_ends_where_c_n_found_is_at_its_threshold",
        ],
    ),
    (
        "ultimate_ratio_target_without_room_for_c_n",
        "robustvt/analysis/bounds.py",
        'need["ratio"] = min(planned, alpha_min - cn / radius)',
        'need["ratio"] = planned',
        ["tests/test_bounds.py::test_thresholds_follow_the_verdicts"],
    ),
    (
        "ultimate_split_without_equal_room",
        "robustvt/analysis/bounds.py",
        "    return cm * (1.0 + lam * g_m)",
        "    return cm * (1.0 + lam * g_n)",
        ["tests/test_bounds.py::test_thresholds_follow_the_verdicts"],
    ),
    (
        "design_margin_scales_w_too",
        "robustvt/design/synthesis.py",
        "self.u, self.w - k * (self.w - self.a), k * self.b, self.w)",
        "self.u, self.a, k * self.b, self.w)",
        ["tests/test_synthesis.py::test_a_design_margin_scales_the_ratio_and_nothing_else"],
    ),
    (
        "next_margin_ignores_the_shortfall",
        "robustvt/design/synthesis.py",
        "    grown = (1 + margin) * min(short * 1.05, MARGIN_GROWTH) - 1",
        "    grown = (1 + margin) * MARGIN_GROWTH - 1",
        ["tests/test_synthesis.py::test_next_margin_grows_by_the_shortfall_within_bounds"],
    ),
    (
        "margin_bisected_from_zero_not_the_last_designed",
        "robustvt/design/synthesis.py",
        "    return 0.5 * (designed + infeasible)",
        "    return 0.5 * infeasible",
        [
            "tests/test_synthesis.py::test_an_infeasible_margin_is_bisected_back_towards_the_last_designed"
        ],
    ),
    (
        "motion_rotated_by_minus_gamma",
        "robustvt/analysis/enclosures.py",
        "q = iv.neg(iv.mul(speed, iv.sin(gamma)))  # Vz sin theta - Vx cos theta",
        "q = iv.mul(speed, iv.sin(gamma))  # Vz sin theta - Vx cos theta",
        ["tests/test_bounds.py::test_enclosures_contain_the_exact_values"],
    ),
    (
        "motion_estimate_heading_error_added_to_gamma",
        "robustvt/analysis/enclosures.py",
        "gamma_h = iv.sub(",
        "gamma_h = iv.add(",
        ["tests/test_bounds.py::test_enclosures_contain_the_exact_values"],
    ),
    (
        "motion_estimate_without_its_velocity_error",
        "robustvt/analysis/enclosures.py",
        "    if not (iv.is_zero(dV[0]) and iv.is_zero(dV[2])):\n",
        "    if False:\n",
        ["tests/test_bounds.py::test_enclosures_contain_the_exact_values"],
    ),
    (
        "motion_terms_of_the_true_model_rotated_operation_by_operation",
        "robustvt/analysis/enclosures.py",
        "    A1, A2, b, C1, C2, _ = _moving_entries(\n"
        "        X[0], X[1], X[2], phi, theta, speed, gamma, (zero, zero, zero), still, "
        "fx, fy, W, dy\n"
        "    )\n",
        "    A1, A2, b, C1, C2 = _entries(\n"
        "        X[0], X[1], X[2], phi, theta, V[0], V[1], V[2], fx, fy, W, dy\n"
        "    )\n",
        ["tests/test_bounds.py::test_the_motion_terms_are_rotated_in_closed_form"],
    ),
    (
        "moving_gains_proved_without_their_ultimate_bound",
        "robustvt/design/synthesis.py",
        '"proved" if v.status == "proved" and reach == "proved" else "not proved"',
        '"proved" if v.status == "proved" else "not proved"',
        [
            "tests/test_synthesis.py::"
            "test_prove_design_stops_where_the_bound_found_lies_outside_the_region",
            "tests/test_synthesis.py::test_moving_gains_are_proved_only_with_their_ultimate_bound",
        ],
    ),
    (
        "ultimate_out_of_reach_never_said",
        "robustvt/design/synthesis.py",
        '        return "outside"\n',
        '        return "open"\n',
        [
            "tests/test_synthesis.py::test_the_ultimate_bounds_reach_after_a_proof",
            "tests/test_synthesis.py::"
            "test_prove_design_stops_where_the_bound_found_lies_outside_the_region",
        ],
    ),
    (
        "ultimate_proved_round_ends_the_rounds_without_its_bound",
        "robustvt/design/synthesis.py",
        '            status = "undecided"  # Theorem 1 proved, its ultimate bound not yet',
        "            pass  # Theorem 1 proved, its ultimate bound not yet",
        ["tests/test_synthesis.py::test_moving_gains_are_proved_only_with_their_ultimate_bound"],
    ),
    (
        "bound_remedy_within_the_studys_own_gain_bounds",
        "robustvt/design/synthesis.py",
        'update = {"objective": "min-bound", "alpha_upper": (limit,) * 3}',
        'update = {"objective": "min-bound", "alpha_upper": cfg.alpha_upper}',
        [
            "tests/test_synthesis.py::"
            "test_prove_design_stops_where_the_bound_found_lies_outside_the_region",
        ],
    ),
    (
        "out_of_reach_statement_quotes_the_proved_bound",
        "robustvt/output/text/design.py",
        "put the ultimate bound at {_g(ultimate['found'])} px or",
        "put the ultimate bound at {_g(ultimate['value'])} px or",
        [
            "tests/test_synthesis.py::"
            "test_prove_design_stops_where_the_bound_found_lies_outside_the_region",
        ],
    ),
    (
        "margin_infeasible_ends_the_rounds",
        "robustvt/design/synthesis.py",
        "            margin = bisected_margin(designed, margin)\n",
        "            margin = None\n",
        [
            "tests/test_synthesis.py::"
            "test_prove_design_bisects_an_infeasible_margin_and_stops_where_it_buys_nothing"
        ],
    ),
    (
        "margin_bisected_though_no_round_is_left",
        "robustvt/design/synthesis.py",
        "            if margin is None or round_ == rounds:",
        "            if margin is None:",
        [
            "tests/test_synthesis.py::"
            "test_prove_design_bisects_an_infeasible_margin_and_stops_where_it_buys_nothing"
        ],
    ),
    (
        "margin_that_buys_nothing_judged_on_the_margin_not_the_room",
        "robustvt/design/synthesis.py",
        '    return record[-1]["check_margin"] < 1.01 * record[-2]["check_margin"]',
        '    return record[-1]["margin"] < 1.01 * record[-2]["margin"]',
        ["tests/test_synthesis.py::test_a_margin_that_only_scales_the_gains_buys_nothing"],
    ),
    (
        "slope_of_a_product_with_both_factors_at_the_centre",
        "robustvt/analysis/intervals.py",
        "lo1, hi1 = _mul_iv(slo, shi, b[0, 0], b[1, 0])",
        "lo1, hi1 = _mul_iv(slo, shi, dlo, dhi)",
        [
            "tests/test_intervals.py::test_the_slope_form_contains_the_exact_values",
            "tests/test_bounds.py::test_the_slope_form_alone_contains_the_exact_values",
        ],
    ),
    (
        "slope_of_a_square_is_the_derivative_at_the_centre",
        "robustvt/analysis/intervals.py",
        "slo, shi = _dn(lo + clo), _up(hi + chi)",
        "slo, shi = _dn(2.0 * clo), _up(2.0 * chi)",
        [
            "tests/test_intervals.py::test_the_slope_form_contains_the_exact_values",
            "tests/test_bounds.py::test_the_slope_form_alone_contains_the_exact_values",
        ],
    ),
    (
        "slope_of_a_reciprocal_over_the_centre_alone",
        "robustvt/analysis/intervals.py",
        "plo, phi = _mul_iv(lo, hi, clo, chi)",
        "plo, phi = _mul_iv(clo, chi, clo, chi)",
        [
            "tests/test_intervals.py::test_the_slope_form_contains_the_exact_values",
            "tests/test_bounds.py::test_the_slope_form_alone_contains_the_exact_values",
        ],
    ),
    (
        "slope_of_a_sine_at_the_centre",
        "robustvt/analysis/intervals.py",
        "                r[2, k], r[3, k] = _mul_iv(clo, chi, a[2, k], a[3, k])",
        "                r[2, k], r[3, k] = _mul_iv(*_cos_iv(a[2, 0], a[3, 0]), a[2, k], a[3, k])",
        ["tests/test_intervals.py::test_the_slope_form_contains_the_exact_values"],
    ),
    (
        "slope_form_about_the_lower_corner",
        "robustvt/analysis/enclosures.py",
        "            c = iv.midpoint(lo[j], hi[j])  # the centre iv.var took",
        "            c = lo[j]",
        [
            "tests/test_bounds.py::test_the_slope_form_of_a_linear_function_is_its_maximum",
            "tests/test_bounds.py::test_the_slope_form_alone_contains_the_exact_values",
        ],
    ),
    (
        "interval_sum_lower_not_outward",
        "robustvt/analysis/intervals.py",
        "r[0, k] = _dn(a[0, k] + b[0, k])",
        "r[0, k] = a[0, k] + b[0, k]",
        ["tests/test_intervals.py::test_a_sum_contains_the_exact_sum"],
    ),
    (
        "interval_sum_upper_not_outward",
        "robustvt/analysis/intervals.py",
        "r[1, k] = _up(a[1, k] + b[1, k])",
        "r[1, k] = a[1, k] + b[1, k]",
        ["tests/test_intervals.py::test_a_sum_contains_the_exact_sum"],
    ),
    (
        "interval_difference_lower_not_outward",
        "robustvt/analysis/intervals.py",
        "r[0, k] = _dn(a[0, k] - b[1, k])",
        "r[0, k] = a[0, k] - b[1, k]",
        ["tests/test_intervals.py::test_a_difference_contains_the_exact_difference"],
    ),
    (
        "interval_difference_upper_not_outward",
        "robustvt/analysis/intervals.py",
        "r[1, k] = _up(a[1, k] - b[0, k])",
        "r[1, k] = a[1, k] - b[0, k]",
        ["tests/test_intervals.py::test_a_difference_contains_the_exact_difference"],
    ),
    (
        "interval_product_lower_not_outward",
        "robustvt/analysis/intervals.py",
        "return 0.0 if a == 0.0 or b == 0.0 else _dn_u(a * b)",
        "return 0.0 if a == 0.0 or b == 0.0 else a * b",
        ["tests/test_intervals.py::test_a_product_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_product_upper_not_outward",
        "robustvt/analysis/intervals.py",
        "return 0.0 if a == 0.0 or b == 0.0 else _up_u(a * b)",
        "return 0.0 if a == 0.0 or b == 0.0 else a * b",
        ["tests/test_intervals.py::test_a_product_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_product_gradient_lower_not_outward",
        "robustvt/analysis/intervals.py",
        "r[0, k] = _dn(lo1 + lo2)",
        "r[0, k] = lo1 + lo2",
        ["tests/test_intervals.py::test_a_product_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_product_gradient_upper_not_outward",
        "robustvt/analysis/intervals.py",
        "r[1, k] = _up(hi1 + hi2)",
        "r[1, k] = hi1 + hi2",
        ["tests/test_intervals.py::test_a_product_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_underflow_lower_not_outward",
        "robustvt/analysis/intervals.py",
        "r = x - (abs(x) * _EPS + _TINY)",
        "r = x - abs(x) * _EPS",
        ["tests/test_intervals.py::test_a_product_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_underflow_upper_not_outward",
        "robustvt/analysis/intervals.py",
        "r = x + (abs(x) * _EPS + _TINY)",
        "r = x + abs(x) * _EPS",
        ["tests/test_intervals.py::test_a_product_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_square_lower_not_outward",
        "robustvt/analysis/intervals.py",
        "return max(_prod_dn(small, small), 0.0), _prod_up(large, large)",
        "return max(small * small, 0.0), _prod_up(large, large)",
        ["tests/test_intervals.py::test_a_square_contains_the_exact_square"],
    ),
    (
        "interval_square_upper_not_outward",
        "robustvt/analysis/intervals.py",
        "return max(_prod_dn(small, small), 0.0), _prod_up(large, large)",
        "return max(_prod_dn(small, small), 0.0), large * large",
        ["tests/test_intervals.py::test_a_square_contains_the_exact_square"],
    ),
    (
        "interval_square_of_a_straddle_from_hi",
        "robustvt/analysis/intervals.py",
        "small, large = 0.0, max(-lo, hi)",
        "small, large = 0.0, hi",
        ["tests/test_intervals.py::test_a_square_contains_the_exact_square"],
    ),
    (
        "interval_reciprocal_lower_not_outward",
        "robustvt/analysis/intervals.py",
        "r[0, 0], r[1, 0] = _dn_u(1.0 / hi), _up_u(1.0 / lo)",
        "r[0, 0], r[1, 0] = 1.0 / hi, _up_u(1.0 / lo)",
        ["tests/test_intervals.py::test_a_reciprocal_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_reciprocal_upper_not_outward",
        "robustvt/analysis/intervals.py",
        "r[0, 0], r[1, 0] = _dn_u(1.0 / hi), _up_u(1.0 / lo)",
        "r[0, 0], r[1, 0] = _dn_u(1.0 / hi), 1.0 / lo",
        ["tests/test_intervals.py::test_a_reciprocal_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_reciprocal_gradient_sign",
        "robustvt/analysis/intervals.py",
        "glo, ghi = _mul_iv(-a[1, k], -a[0, k], s_lo, s_hi)",
        "glo, ghi = _mul_iv(a[0, k], a[1, k], s_lo, s_hi)",
        ["tests/test_intervals.py::test_a_reciprocal_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_abs_of_a_straddle_from_hi",
        "robustvt/analysis/intervals.py",
        "r[0, 0], r[1, 0] = 0.0, max(-lo, hi)",
        "r[0, 0], r[1, 0] = 0.0, hi",
        [
            "tests/test_intervals.py::test_an_absolute_value_and_its_generalized_gradient_contain_the_exact_ones"
        ],
    ),
    (
        "interval_sine_lower_not_padded",
        "robustvt/analysis/intervals.py",
        "slo = min(s1, s2) - _TRIG_PAD",
        "slo = min(s1, s2)",
        ["tests/test_intervals.py::test_a_sine_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_sine_upper_not_padded",
        "robustvt/analysis/intervals.py",
        "shi = max(s1, s2) + _TRIG_PAD",
        "shi = max(s1, s2)",
        ["tests/test_intervals.py::test_a_sine_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_cosine_lower_not_padded",
        "robustvt/analysis/intervals.py",
        "clo = min(c1, c2) - _TRIG_PAD",
        "clo = min(c1, c2)",
        ["tests/test_intervals.py::test_a_cosine_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_cosine_upper_not_padded",
        "robustvt/analysis/intervals.py",
        "chi = max(c1, c2) + _TRIG_PAD",
        "chi = max(c1, c2)",
        ["tests/test_intervals.py::test_a_cosine_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "interval_cosine_misses_its_minimum",
        "robustvt/analysis/intervals.py",
        "if _contains(lo, hi, np.pi):",
        "if _contains(lo, hi, 2.0 * np.pi):",
        ["tests/test_intervals.py::test_a_cosine_and_its_gradient_contain_the_exact_ones"],
    ),
    (
        "noise_seed_relative_to_the_chunk",
        "robustvt/validation/montecarlo.py",
        "child_seed(seed, key, first + j, TrialKey.NOISE)",
        "child_seed(seed, key, j, TrialKey.NOISE)",
        [
            "tests/test_montecarlo.py::test_noise_dropout_and_latency_do_not_depend_on_chunks_or_workers"
        ],
    ),
    (
        "world_seed_relative_to_the_chunk",
        "robustvt/validation/montecarlo.py",
        "rngs = [np.random.default_rng(child_seed(seed, key, first + j)) for j in range(count)]",
        "rngs = [np.random.default_rng(child_seed(seed, key, j)) for j in range(count)]",
        [
            "tests/test_montecarlo.py::test_noise_dropout_and_latency_do_not_depend_on_chunks_or_workers"
        ],
    ),
    (
        "latency_seed_relative_to_the_chunk",
        "robustvt/validation/montecarlo.py",
        "child_seed(seed, key, first + j, TrialKey.LATENCY)",
        "child_seed(seed, key, j, TrialKey.LATENCY)",
        [
            "tests/test_montecarlo.py::test_noise_dropout_and_latency_do_not_depend_on_chunks_or_workers"
        ],
    ),
    (
        "counterexample_without_the_turn_rate",
        "robustvt/validation/falsify.py",
        'target |= {"speed": w["speed"], "turn_rate": w["turn_rate"]}',
        'target |= {"speed": w["speed"]}',
        [
            "tests/test_falsify.py::test_a_counterexample_re_read_from_its_toml_is_the_failing_world_whole[moving]"
        ],
    ),
    (
        "counterexample_without_the_speed",
        "robustvt/validation/falsify.py",
        'target |= {"speed": w["speed"], "turn_rate": w["turn_rate"]}',
        'target |= {"turn_rate": w["turn_rate"]}',
        [
            "tests/test_falsify.py::test_a_counterexample_re_read_from_its_toml_is_the_failing_world_whole[moving]"
        ],
    ),
    (
        "counterexample_at_the_lowest_latency",
        "robustvt/validation/falsify.py",
        '{"latency": study.robot.latency_max}',
        '{"latency": study.robot.latency_range[0]}',
        [
            "tests/test_falsify.py::test_a_counterexample_re_read_from_its_toml_is_the_failing_world_whole[static]"
        ],
    ),
    (
        "counterexample_heading_from_the_tilt",
        "robustvt/validation/falsify.py",
        '"theta": [theta, theta],',
        '"theta": [phi, phi],',
        [
            "tests/test_falsify.py::test_a_counterexample_re_read_from_its_toml_is_the_failing_world_whole[static]"
        ],
    ),
    (
        "counterexample_without_its_seed",
        "robustvt/validation/falsify.py",
        'f"seed = {study.seed}",',
        '"seed = 1",',
        [
            "tests/test_falsify.py::test_a_counterexample_re_read_from_its_toml_is_the_failing_world_whole[static]"
        ],
    ),
    (
        "delay_line_reads_the_frame_just_written",
        "robustvt/model/simulation.py",
        "slot = (k - d) % (d + 1)",
        "slot = k % (d + 1)",
        [
            "tests/test_simulation.py::test_the_delay_line_hands_the_controller_the_frame_of_latency_steps_ago"
        ],
    ),
    (
        "delay_line_one_step_late",
        "robustvt/model/simulation.py",
        "fresh = k >= d",
        "fresh = k > d",
        [
            "tests/test_simulation.py::test_the_delay_line_hands_the_controller_the_frame_of_latency_steps_ago"
        ],
    ),
    (
        "lost_frame_judged_when_taken_not_when_due",
        "robustvt/model/simulation.py",
        "dropped[i, k - d]",
        "dropped[i, k]",
        [
            "tests/test_simulation.py::test_a_lost_frame_leaves_the_controller_the_last_one_that_arrived"
        ],
    ),
    (
        "inner_radius_to_the_farther_face",
        "robustvt/analysis/region.py",
        "np.minimum(xbar - lo, hi - xbar)",
        "np.maximum(xbar - lo, hi - xbar)",
        ["tests/test_constants.py"],
    ),
    (
        "inner_radius_of_the_roomiest_coordinate",
        "robustvt/analysis/region.py",
        "room = float(np.min(np.minimum(",
        "room = float(np.max(np.minimum(",
        ["tests/test_constants.py"],
    ),
    (
        "inner_radius_ball_over_the_box",
        "robustvt/analysis/region.py",
        "min(radius, room)",
        "max(radius, room)",
        ["tests/test_constants.py"],
    ),
    (
        "order_statistic_one_sample_more",
        "robustvt/analysis/statistics.py",
        "-math.expm1(math.log(beta) / n)",
        "-math.expm1(math.log(beta) / (n + 1))",
        [
            "tests/test_robustness.py::test_the_order_statistic_eps_solves_one_minus_eps_to_the_n_equals_beta"
        ],
    ),
    (
        "samples_needed_rounds_down",
        "robustvt/analysis/statistics.py",
        "return math.ceil(math.log(beta) / math.log1p(-eps) - 1e-12)",
        "return math.floor(math.log(beta) / math.log1p(-eps) - 1e-12)",
        ["tests/test_robustness.py::test_order_statistic_certificate_against_simulation"],
    ),
    (
        "scenario_counts_d_support_constraints",
        "robustvt/analysis/statistics.py",
        "binom.cdf(d - 1, n, e)",
        "binom.cdf(d, n, e)",
        [
            "tests/test_robustness.py::test_scenario_bound_reduces_to_the_order_statistic_for_one_variable"
        ],
    ),
    (
        "evt_endpoint_below_the_location",
        "robustvt/analysis/statistics.py",
        "endpoint = loc + scale / c if c > 0 else None",
        "endpoint = loc - scale / c if c > 0 else None",
        ["tests/test_robustness.py::test_evt_estimate_of_a_bounded_distribution"],
    ),
    (
        "law_17_left_wheel_gamma_sign",
        "robustvt/model/quantization.py",
        "ql = law_entry(ql, vl, 0.5 * g1 - g2 / D, wheel_step)",
        "ql = law_entry(ql, vl, 0.5 * g1 + g2 / D, wheel_step)",
        ["tests/test_quantization.py::test_law_17"],
    ),
    (
        "law_17_moves_where_the_snc_holds",
        "robustvt/model/quantization.py",
        "(gamma * (q - x) < 0.0)",
        "(gamma * (q - x) <= 0.0)",
        ["tests/test_quantization.py::test_law_17"],
    ),
    (
        "floor_mode_ceils",
        "robustvt/model/quantization.py",
        "return step * np.floor(x / step)",
        "return step * np.ceil(x / step)",
        ["tests/test_quantization.py::test_modes_on_known_values"],
    ),
    # the words of the result files, at their places (output/text)
    (
        "verdict_statement_out_of_its_place",
        "robustvt/output/text/records.py",
        'insert_after(v.to_dict(), "proof_run", "statement"',
        'insert_after(v.to_dict(), "excess_upper", "statement"',
        ["tests/test_results.py::test_a_verdict_is_proved_only_below_alpha_min_by_a_sound_bound"],
    ),
    (
        "cell_agreement_after_its_failures",
        "robustvt/output/text/records.py",
        'data = insert_after(data, "prediction", "agreement", agreement(cell))',
        'data = insert_after(data, "failure_kinds", "agreement", agreement(cell))',
        ["tests/test_results.py::test_the_words_keep_their_places_in_the_json"],
    ),
    (
        "agreement_names_the_prediction_for_a_proof",
        "robustvt/output/text/sweep.py",
        'missed = "proved bound" if claim == "proved" else "certified prediction"',
        'missed = "certified prediction" if claim == "proved" else "proved bound"',
        ["tests/test_results.py::test_a_cell_says_whether_its_trials_meet_its_claim"],
    ),
    (
        "found_delay_box_worded_as_proved",
        "robustvt/output/text/latency.py",
        'if info["box"] == "proved":',
        'if info["box"] in ("proved", "found"):',
        ["tests/test_results.py::test_the_words_keep_their_places_in_the_json"],
    ),
    (
        "sampled_not_covered_in_its_keys",
        "robustvt/output/text/scope.py",
        '", ".join(NOT_COVERING[x] for x in sampled.not_covering)',
        '", ".join(sampled.not_covering)',
        ["tests/test_sampled.py::test_a_sampled_verdict_says_why_in_the_text_layer"],
    ),
    (
        "advice_words_a_designed_verdict_of_none",
        "robustvt/design/advice.py",
        "if not fails and infeasible is None and designed_verdict is not None:",
        "if not fails and infeasible is None:",
        ["tests/test_advice.py::test_a_bound_outside_the_region_without_a_design_goes_to_c_n"],
    ),
    (
        "late_convergence_after_the_end_unsaid",
        "robustvt/output/text/sweep.py",
        '"after the end of the run" if slow.median == float("inf")',
        '"after the end of the run" if slow.median == 0.0',
        ["tests/test_results.py::test_the_words_keep_their_places_in_the_json"],
    ),
    (
        "one_thread_batch_leaves_numba_on_one_thread",
        "robustvt/analysis/enclosures.py",
        "        numba.set_num_threads(before)\n",
        "        pass\n",
        [
            "tests/test_bounds.py::test_a_small_batch_on_one_thread_is_the_same_kernel_as_a_large_one"
        ],
    ),
    (
        "kernels_stage_skips_the_simulator",
        "robustvt/pipeline.py",
        "                warm_simulation(study)\n",
        "                pass\n",
        [
            "tests/test_budget.py::test_a_first_run_compiles_every_kernel_of_the_run_in_its_first_stage"
        ],
    ),
    (
        "kernels_cache_read_as_always_full",
        "robustvt/pipeline.py",
        "        return bool(kernel._cache._cache_file._load_index())",
        "        return True",
        [
            "tests/test_budget.py::test_a_first_run_compiles_every_kernel_of_the_run_in_its_first_stage"
        ],
    ),
    # issue 20: lambda_max(sym M) from the symmetric interval matrix; the gaps closed together
    (
        "sym_vertex_matrix_off_its_sign_pattern",
        "robustvt/analysis/enclosures.py",
        "            s12 = hi[5] if z1 * z2 > 0 else lo[5]",
        "            s12 = hi[5]",
        ["tests/test_bounds.py::test_the_interval_matrix_bound_covers_its_members_and_is_attained"],
    ),
    (
        "sylvester_without_the_determinant",
        "robustvt/analysis/enclosures.py",
        "    return det_lo > 0.0",
        "    return True",
        ["tests/test_bounds.py::test_positive_definiteness_is_proved_only_where_it_holds"],
    ),
    (
        "lambda_max_margin_below_the_eigenvalue",
        "robustvt/analysis/enclosures.py",
        "        mu = iv._up(lam + delta)",
        "        mu = lam - delta",
        [
            "tests/test_bounds.py::test_the_lambda_max_bound_is_above_the_exact_eigenvalue_and_close_to_it"
        ],
    ),
    (
        "sym_entry_range_without_its_slope_terms",
        "robustvt/analysis/enclosures.py",
        "            slo, shi = iv._dn(slo + p_lo), iv._up(shi + p_hi)",
        "            slo, shi = iv._dn(slo + 0.0 * p_lo), iv._up(shi + 0.0 * p_hi)",
        ["tests/test_bounds.py::test_the_entries_of_sym_m_are_enclosed_over_each_box"],
    ),
    (
        "sym_gradient_row_sum_without_the_off_diagonal",
        "robustvt/analysis/enclosures.py",
        "                rows[l] += e",
        "                rows[l] += 0.0",
        ["tests/test_bounds.py::test_the_sym_gradient_bounds_the_change_of_lambda_max"],
    ),
    (
        "close_gaps_runs_the_one_that_spent_most",
        "robustvt/analysis/bounds.py",
        "        kind = min(open_, key=lambda k: searches[k].seconds)",
        "        kind = max(open_, key=lambda k: searches[k].seconds)",
        [
            "tests/test_bounds.py::test_closing_the_gaps_together_shares_the_budget_among_those_still_open"
        ],
    ),
    (
        "mirror_with_db_among_its_slots",
        "robustvt/analysis/bounds.py",
        'MIRROR_SLOTS = ("fx", "fy", "W", "dy", "D", "tilt_bias",',
        'MIRROR_SLOTS = ("dB", "fx", "fy", "W", "dy", "D", "tilt_bias",',
        ["tests/test_bounds.py::test_the_mirror_is_not_used_where_a_quantity_breaks_it"],
    ),
    (
        "mirror_of_a_lopsided_clipping_box",
        "robustvt/analysis/bounds.py",
        "        if xbar[0] != 0.0 or box_lo[0] != -box_hi[0]:\n",
        "        if xbar[0] != 0.0:\n",
        ["tests/test_bounds.py::test_the_mirror_is_not_used_where_a_quantity_breaks_it"],
    ),
    (
        "mirror_halves_n_y_on_face_0_too",
        "robustvt/analysis/bounds.py",
        '            lo[faces[:, 0] >= 2, self.names.index("n[0]")] = 0.0\n',
        '            lo[:, self.names.index("n[0]")] = 0.0\n',
        ["tests/test_bounds.py::test_the_mirror_leaves_every_value_unchanged_where_it_is_used"],
    ),
]


def _copy(dest: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc", ".pytest_cache")
    for name in ("robustvt", "tests", "studies", "notebooks", "docs"):
        if (ROOT / name).exists():
            shutil.copytree(ROOT / name, dest / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, dest / name)


def run(mutant, verbose=False) -> tuple[str, str]:
    """(outcome, the test that caught it): 'caught', 'missed', 'stale' (the original text
    is not there exactly once) or an error of pytest's."""
    _, file, old, new, tests = mutant
    # numba finds a cached kernel by its file's path and time stamp: the same place for
    # every copy (copy2 keeps the time stamps of the files not planted in)
    tmp = Path(tempfile.gettempdir()) / f"robustvt-mutant{_PLACE}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        _copy(tmp)
        path = tmp / file
        text = path.read_text()
        if text.count(old) != 1:
            return "stale", ""
        path.write_text(text.replace(old, new))
        env = {**os.environ, "PYTHONPATH": str(tmp), "MPLBACKEND": "Agg"}
        env.pop("NUMBA_CACHE_DIR", None)  # the copy's own, keyed on its sources
        env["XDG_CACHE_HOME"] = f"{_CACHE}{_PLACE}"
        command = [
            sys.executable,
            "-m",
            "pytest",
            "-x",
            "-q",
            "-rf",  # the summary names the failing test: the one that caught the mutant
            "-m",
            "slow or not slow",  # a test named here runs, marked slow or not
            "-n",
            "0",
            "-p",
            "no:cacheprovider",
            *tests,
        ]
        result = subprocess.run(command, cwd=tmp, env=env, capture_output=True, text=True)
        if verbose:
            print(result.stdout[-2000:])
        failed = [ln.split()[1] for ln in result.stdout.splitlines() if ln.startswith("FAILED ")]
        if result.returncode == 0:
            return "missed", ""
        if result.returncode in (1,):  # tests failed: caught
            return "caught", failed[0] if failed else "?"
        return f"error (pytest exit {result.returncode})", ""
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        _forget_planted_kernels()


#: The kernel cache the copies share (robustvt keeps a folder per key in it)
_CACHE = Path(tempfile.gettempdir()) / "robustvt-mutant-cache"
#: The copy's and the cache's suffix: one per run going on at once (``--start``)
_PLACE = ""


def _forget_planted_kernels() -> None:
    """Remove the kernels compiled from a planted copy: only the unplanted key is reused."""
    sys.path.insert(0, str(ROOT))
    try:
        import robustvt
    finally:
        sys.path.pop(0)
    keep = f"robustvt-{robustvt.__version__}-{robustvt.KERNEL_SOURCES}"
    for folder in (Path(f"{_CACHE}{_PLACE}") / "robustvt" / "numba").glob("robustvt-*"):
        if folder.name != keep:
            shutil.rmtree(folder, ignore_errors=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-k", default="", help="only mutants whose name contains this")
    parser.add_argument("--list", action="store_true", help="list the mutants and stop")
    parser.add_argument("-v", "--verbose", action="store_true")
    parser.add_argument(
        "--start",
        type=int,
        default=0,
        help="begin at this mutant of the list, in a copy and a kernel cache of its own "
        "(a second run beside a first: the machine's other core)",
    )
    parser.add_argument("--stop", type=int, help="end before this mutant of the list")
    args = parser.parse_args(argv)
    global _PLACE
    _PLACE = f"-{args.start}" if args.start else ""
    chosen = [m for m in MUTANTS[args.start : args.stop] if args.k in m[0]]
    if args.list:
        for m in chosen:
            print(f"{m[0]:44s} {m[1]}")
        return 0
    caught = 0
    for mutant in chosen:
        start = time.perf_counter()
        outcome, by = run(mutant, args.verbose)
        caught += outcome == "caught"
        seconds = time.perf_counter() - start
        print(f"{mutant[0]:44s} {outcome:8s} {seconds:6.1f} s  {by}", flush=True)
    print(f"caught {caught}/{len(chosen)} planted")
    return 0 if caught == len(chosen) else 1


if __name__ == "__main__":
    sys.exit(main())
