"""Ways of computing the root RMP ``(M_r, f_r)``; :mod:`sb3_rmp2.rmp.solver` picks one by name."""

from sb3_rmp2.rmp.backends.direct import direct_root_rmp
from sb3_rmp2.rmp.backends.forward import forward_root_rmp
from sb3_rmp2.rmp.backends.reverse import reverse_root_rmp

__all__ = ["direct_root_rmp", "forward_root_rmp", "reverse_root_rmp"]
