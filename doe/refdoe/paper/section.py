"""A part of the reproduction report: its text, its checks and its figures."""
from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd


@dataclass
class Section:
    title: str
    body: list[str] = field(default_factory=list)     # markdown paragraphs
    checks: list[dict] = field(default_factory=list)  # rows of checks.csv
    figures: list[str] = field(default_factory=list)  # file names in the output folder

    def add(self, *paragraphs: str) -> None:
        self.body.extend(paragraphs)

    def markdown(self) -> str:
        return "\n\n".join([f"## {self.title}"] + self.body)


def md_table(df: pd.DataFrame, index: bool = True, floatfmt: str = ".4g") -> str:
    """A DataFrame as a GitHub-markdown table (no optional dependency)."""
    cols = ([df.index.name or ""] if index else []) + [str(c) for c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for idx, row in df.iterrows():
        cells = [str(idx)] if index else []
        for v in row:
            if isinstance(v, float):
                cells.append("–" if pd.isna(v) else format(0.0 if abs(v) < 1e-9 else v, floatfmt))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def mismatch_lines(checks: list[dict], explanations: dict[tuple[str, str], str]) -> str:
    """Bullet list of the mismatching checks of a section with their explanations."""
    out, seen = [], set()
    for c in checks:
        if c["status"] != "mismatch":
            continue
        why = explanations.get((c["row"], c["column"]), "")
        if why and why in seen:
            why = "same explanation as above"
        seen.add(why)
        out.append(f"- {c['row']} / {c['column']}: printed {c['published']}, recomputed "
                   f"{c['computed']:.6g} (difference {c['difference']:+.4g})"
                   + (f" — {why}" if why else ""))
    return "\n".join(out) if out else "- none"
