"""``tangential history``: LIGGGHTS' Mindlin-like spring on the accumulated tangential displacement
xi (3 values per contact), with a dashpot while sticking and Coulomb sliding; not a member of the
paper's family (5), whose tangential force has no spring."""
from continuum.laws.tangential import TANGENTIAL_ONLY_KEYS, TangentialModel

MODEL = TangentialModel(
    "history", keys=TANGENTIAL_ONLY_KEYS, force=True, history=True, history_columns=3, paper_family=False,
    pair_style="tangential history",
    kernel_note="tangential = history is a Mindlin-like spring with Coulomb sliding: not a member of the paper's "
                "family (5); only its dashpot part enters nu and lambda, and the spring adds elasticity the "
                "paper's model does not have")
