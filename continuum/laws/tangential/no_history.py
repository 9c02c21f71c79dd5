"""``tangential no_history``: a viscous tangential force capped by Coulomb friction,
F_t = -min(gamma_t, mu |F_n| / |v_t|) v_t: the paper's form (5) with delta = 1."""
from continuum.laws.tangential import TANGENTIAL_ONLY_KEYS, TangentialModel

MODEL = TangentialModel("no_history", keys=TANGENTIAL_ONLY_KEYS, force=True, history=False, history_columns=0,
                        paper_family=True, pair_style="tangential no_history")
