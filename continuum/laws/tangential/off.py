"""``tangential off``: no tangential force. LIGGGHTS' ``pair_style`` then names no tangential model;
the material has no friction (and the stiffness laws no kt, gammat)."""
from continuum.laws.tangential import TangentialModel

MODEL = TangentialModel("off", keys=(), force=False, history=False, history_columns=0, paper_family=True,
                        pair_style="", kernel_note="tangential = off: psi = 0")
