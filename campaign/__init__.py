"""Seeded adversarial reliability campaign of anisomesh (issue 12): ``cases`` draws a case
from an integer seed, ``run`` runs cases in capped processes and classifies them.  Not part
of the installed package; run ``python3 -m campaign --help`` from the repository root."""
