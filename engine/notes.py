"""What the report says about a landscape beyond its numbers: typed notes.

Every stage of the generator returns the notes it has (a spec normalised, an interval
relaxed, a road link left out) as ``Note(kind, text)``; the report sorts them by kind, not by
matching words in the text.
"""
from __future__ import annotations

from typing import Literal, NamedTuple

#: normalisation: the spec's numbers were rescaled or mapped (rounded shares, hectares);
#: relaxation: a rule of the spec or the generator gave way (an interval, the isoline, the
#: tree line, a grid taking the place of the spec's shares); note: anything else worth saying.
Kind = Literal["normalisation", "relaxation", "note"]


class Note(NamedTuple):
    kind: Kind
    text: str


def texts(notes: list[Note], *kinds: Kind) -> list[str]:
    """The texts of the notes of these kinds (every kind when none is named), in order."""
    return [n.text for n in notes if not kinds or n.kind in kinds]
