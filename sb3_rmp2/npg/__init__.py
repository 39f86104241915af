"""NPG, laid out as SB3 and sb3-contrib lay out an algorithm: the algorithm (:mod:`.npg`), its
Fisher-vector products and conjugate gradient (:mod:`.fisher`) and its rollout buffer (:mod:`.buffers`)."""

from sb3_rmp2.npg.npg import NPG, NPG_PRESETS, STEP_SIZE_MODES

__all__ = ["NPG", "NPG_PRESETS", "STEP_SIZE_MODES"]
