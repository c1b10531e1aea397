"""The claims the report judges, in one registry: the paper's claims of Sec. 4.2 (and
Table 2) and the robust variant's targets T1–T5 (ours), each with where it is made, what it
says, the test that decides it and its judge (``judges``)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

from ..analysis.report_numbers import FINAL_WINDOW, IC_SATURATION_WINDOW, PRECISION_SKIP, TOL
from ..studies.robust import EXCITATION_TOL, ROBUST, SIGMA_PRESETS
from .judges import (
    CHATTER_CAVEAT,
    CHATTER_HOLDS,
    EFFORT_EQUAL,
    ESTIMATE_CAVEAT,
    ESTIMATE_HOLDS,
    IC_HORIZON,
    JUMP_RECOVERY,
    OVERSHOOT,
    PAPER_TABLE2,
    PRECISION_CAVEAT,
    PRECISION_HOLDS,
    ROBUST_IC_HORIZON,
    TABLE2_FACTOR,
    Verdict,
    judge_chattering,
    judge_disturbance,
    judge_equal_effort,
    judge_errors_to_zero,
    judge_estimates,
    judge_highest_smc_effort,
    judge_highest_smc_tracking,
    judge_initial,
    judge_initial_saturation,
    judge_lowest_tracking,
    judge_precision,
    judge_robust_complete,
    judge_robust_estimates,
    judge_robust_initial,
    judge_robust_jumps,
    judge_robust_sigma,
    judge_saturation,
    judge_smc_residual,
    judge_table2,
    judge_table2_ratios,
    judge_tracking,
)
from .outline import ref

#: Name of the controller comparison experiment in the claims table, and its source.
COMPARISON = "comparison"
COMPARISON_SOURCE = "Fig. 9, Table 2"


@dataclass(frozen=True)
class Claim:
    """``quote`` of the paper (or a target of ours) made in ``source`` on ``experiment``,
    decided by ``judge`` on that experiment's measured numbers; ``test`` says how."""

    experiment: str
    source: str
    quote: str
    test: str
    judge: Callable[[dict], Verdict]


#: The robust variant's targets (ours, not claims of the paper): (name, target, test,
#: judge), the test being what the judge checks.
ROBUST_TARGETS = (
    ("T1", "every paper experiment (and the excitation preset) completes",
     "success of the robust variant's run on each of the six presets and on excitation",
     judge_robust_complete),
    ("T2", f"after each 1 rad state jump every error back within ±{TOL} rad within "
           f"{JUMP_RECOVERY:g} s, staying until the next jump",
     f"disturbances preset: for each jump and each of e_ε, e_ψ, e_θ, the time until |e| "
     f"stays < {TOL} rad up to the next jump (end of run after the last) ≤ {JUMP_RECOVERY:g} s",
     judge_robust_jumps),
    ("T3", f"from ε = ψ = θ = 0.25 rad every error within ±{TOL} rad within "
           f"{ROBUST_IC_HORIZON:g} s",
     f"initial-conditions preset: the time from which all |e| < {TOL} rad to the end "
     f"≤ {ROBUST_IC_HORIZON:g} s (and before the end of the run)",
     judge_robust_initial),
    ("T4", f"σ_e of {', '.join(SIGMA_PRESETS)} no worse than the paper preset's nominal σ_e",
     f"σ_e of each ≤ σ_e of the paper preset's nominal run ({ref('claims')})",
     judge_robust_sigma),
    ("T5", f"on the excitation preset all four estimates within {EXCITATION_TOL:.0%} of their "
           "true values from some time on",
     f"time from which every |P̂ − P|/|P| < {EXCITATION_TOL:.0%} to the end of the 120 s "
     "run is finite (reported for the paper preset too)",
     judge_robust_estimates),
)  # fmt: skip

#: Every claim of the report, in the order of its claims table.
CLAIMS: tuple[Claim, ...] = (
    Claim("nominal", "Sec. 4.2.1, Fig. 4",
          "the motion tracking errors converge gradually to zero after each reference "
          "trajectory change",
          f"every error settles into ±{TOL} rad after each of its axis's events before the "
          f"next, and final |e| < {TOL} rad", judge_tracking),
    Claim("nominal", "Sec. 4.2.1, Fig. 5",
          "The adaptive parameters show good convergence to their nominal values",
          f"final |P̂ − P|/|P| of every estimate < {ESTIMATE_HOLDS:.0%} "
          f"(caveat: < {ESTIMATE_CAVEAT:.0%})", judge_estimates),
    Claim("nominal", "Table 2", "proposed method: σ_e = 0.05",
          f"our σ_e within a factor {TABLE2_FACTOR:g} (never better than a caveat)",
          partial(judge_table2, key="sigma_e", paper=PAPER_TABLE2["sigma_e"])),
    Claim("nominal", "Table 2", "proposed method: σ_c = 1.4×10⁴",
          f"our σ_c within a factor {TABLE2_FACTOR:g} (never better than a caveat)",
          partial(judge_table2, key="sigma_c", paper=PAPER_TABLE2["sigma_c"])),
    Claim("disturbances", "Sec. 4.2.2, Fig. 6",
          "even under the disturbances the controller is efficient in decaying the errors to "
          "approximately zero without significant overshoot or oscillations",
          f"run keeps control; every error settles into ±{TOL} rad after each event, final "
          f"|e| < {TOL} rad, overshoot < {OVERSHOOT:.0%} of the jump", judge_disturbance),
    Claim("disturbances", "Sec. 4.2.2, Fig. 6e",
          "the saturation of control signals at ±20",
          "run keeps control and v1, v2 or u2 is clipped at some sample", judge_saturation),
    Claim("mass-x2", "Sec. 4.2.3, Fig. 7a,c",
          "controller is able to get the tracking errors to converge to zero (mass doubled)",
          f"as nominal: settling into ±{TOL} rad after each event, final |e| < {TOL} rad "
          f"(caveat: final only)", judge_tracking),
    Claim("mass-half", "Sec. 4.2.3, Fig. 7b,d",
          "controller is able to get the tracking errors to converge to zero (mass halved)",
          f"as nominal: settling into ±{TOL} rad after each event, final |e| < {TOL} rad "
          f"(caveat: final only)", judge_tracking),
    Claim("initial-conditions", "Sec. 4.2.4, Fig. 8",
          "All angles converge quickly to their desired trajectories (shown for 3 s)",
          f"every error within ±{TOL} rad within {IC_HORIZON:g} s and after each event, final "
          f"|e| < {TOL} rad (caveat: final only)", judge_initial),
    Claim("initial-conditions", "Sec. 4.2.4, Fig. 8e",
          "control signals raising saturation and decreasing gradually as the initial "
          "tracking errors are minimized",
          f"saturated within the first {IC_SATURATION_WINDOW:g} s and not in the last "
          f"{FINAL_WINDOW:g} s (caveat: less at the end)", judge_initial_saturation),
    Claim("sine", "Sec. 4.2.6, Fig. 10",
          "the proposed controller tracks all trajectories with high precision",
          f"max |e| of every axis after {PRECISION_SKIP:g} s < {PRECISION_HOLDS} rad "
          f"(caveat: < {PRECISION_CAVEAT} rad)", judge_precision),
    Claim(COMPARISON, "Sec. 4.2.5, Table 2",
          "The proposed adaptive control method yields the lowest tracking performance index",
          "σ_e of adaptive < σ_e of pid and smc (caveat: smc-boundary's σ_e, or lqr's σ_e of "
          "ε+ψ, as low or lower)", judge_lowest_tracking),
    Claim(COMPARISON, "Sec. 4.2.5, Table 2",
          "with a control effort equal to that of the PID controller",
          f"σ_c of pid within ±{EFFORT_EQUAL:.0%} of adaptive's (caveat: σ_c of v2 + u2 differs "
          f"by more than a factor {TABLE2_FACTOR:g}; or totals only within a factor "
          f"{TABLE2_FACTOR:g})", judge_equal_effort),
    Claim(COMPARISON, "Sec. 4.2.5, Table 2",
          "The adaptive SMC achieves the highest tracking performance index",
          "σ_e of smc > σ_e of adaptive and pid, and so is its σ_e of ε+ψ (caveat: σ_e only)",
          judge_highest_smc_tracking),
    Claim(COMPARISON, "Sec. 4.2.5, Table 2",
          "The adaptive SMC achieves the highest [...] control effort",
          "σ_c of smc > σ_c of adaptive and pid", judge_highest_smc_effort),
    Claim(COMPARISON, "Sec. 4.2.5, Fig. 9c",
          "the proposed adaptive controller is able to bring the tracking errors to zero over "
          "time", f"adaptive: final |e| < {TOL} rad on every axis", judge_errors_to_zero),
    Claim(COMPARISON, "Sec. 4.2.5, Fig. 9a",
          "unlike sliding-mode control [it brings the tracking errors to zero]",
          f"smc: final |e_ε| or |e_ψ| ≥ {TOL} rad (caveat: only final |e_θ| ≥ {TOL} rad)",
          judge_smc_residual),
    Claim(COMPARISON, "Sec. 4.2.5, Fig. 9a",
          "switching frequency is limited in real-life applications and results in "
          "discretization chattering problem [...] the boundary solution can be used",
          f"control variation Σ|Δv1| + |Δv2| + |Δu2| of smc ≥ {CHATTER_HOLDS:g}× that of "
          f"smc-boundary (caveat: ≥ {CHATTER_CAVEAT:g}×)", judge_chattering),
    Claim(COMPARISON, "Table 2",
          "σ_e: PID/proposed = 0.40/0.05 = 8.0, SMC/proposed = 0.76/0.05 = 15.2",
          f"both our ratios within a factor {TABLE2_FACTOR:g} of the paper's (never better "
          "than a caveat)", partial(judge_table2_ratios, key="sigma_e")),
    Claim(COMPARISON, "Table 2",
          "σ_c: PID/proposed = 1.4×10⁴/1.4×10⁴ = 1.0, SMC/proposed = 2.3×10⁴/1.4×10⁴ = 1.64",
          f"both our ratios within a factor {TABLE2_FACTOR:g} of the paper's (never better "
          "than a caveat)", partial(judge_table2_ratios, key="sigma_c")),
    *(Claim(ROBUST, f"target {name} (ours, not in the paper)", target, f"{name}: {test}", judge)
      for name, target, test, judge in ROBUST_TARGETS),
)  # fmt: skip


def assess(measured: dict[str, dict]) -> list[tuple[Claim, Verdict]]:
    """The verdict of every claim whose experiment was run (``measured``: experiment ->
    its measured numbers; the comparison's are its rows by controller)."""
    return [(c, c.judge(measured[c.experiment])) for c in CLAIMS if c.experiment in measured]


def assess_robust(m: dict) -> list[tuple[str, Verdict]]:
    """(target, verdict) of the five robust targets on ``m`` (``robust_numbers``)."""
    return [(name, judge(m)) for name, _, _, judge in ROBUST_TARGETS]
