"""Inconsistencies of the paper's text that are not tied to one table's recomputation."""
from __future__ import annotations

from refdoe.paper.inputs import PaperInputs
from refdoe.paper.section import Section


def text_section(inp: PaperInputs) -> Section:
    sec = Section("Other points of the text")
    sv = inp.num["sieve_fractions"]["mass_percent"].astype(float)
    t2 = inp.num["table2"].set_index("symbol")
    t5 = inp.num["table5"]
    sec.add(
        f"- Sieve fractions (§2.1): six classes, seven percentages; they sum to {sv.sum():.1f} %, "
        f"and to {sv.sum() - 0.7:.1f} % without the '0.7%' printed without a comma after '5.2%' — "
        "the likeliest reading is that 0.7 is spurious and ≥5 mm is 7 %. Recorded as published.",
        f"- Measured angle: 36.99° (§2.1); §3.3.3 optimises 'with a target angle of "
        f"{inp.target_angle_333}°'. This reproduction uses the measurement, 36.99°.",
        f"- The steepest-ascent path starts at B = {t5.iloc[0, 1]:g}, C = {t5.iloc[0, 2]:g}, "
        f"F = {t5.iloc[0, 3]:g}; Table 2's screening low levels are B {t2.loc['B', 'low']:g}, "
        f"C {t2.loc['C', 'low']:g}, F {t2.loc['F', 'low']:g} (C starts below the screened range).",
        "- Eq. 16 writes θ and the letters A, B, C; it is the OD model in the factors B, C, F.",
        "- §3.3.2 says Fig. 7 shows that 'the rolling friction coefficient (B)' is steeper than "
        "'the static friction coefficient (F)': B is the static and F the soil–steel rolling "
        "friction in Table 2; the names are swapped in the text.",
        "- Eq. 9 is introduced as 'the normal damping force' but is the tangential spring force; "
        "Eq. 11 likewise is the tangential damping force (no effect on the statistics here).",
        "- 'Table 3 average error 2–4.5°' and 'Table 6 average error 0.5–2.5°' do not say against "
        "what (the measured 36.99° lies above every angle of Table 3), so they are not checked.")
    return sec
