"""Feet: the heel and big toe of each foot in 3-D from their pixels and the reconstructed ankle
(docs/design.md, "Feet"): ``postures`` (two depths per point, the knowledge, the smoothest
sequence), ``fit`` (the rigid foot fitted to the pixels), ``feet.reconstruct_feet``."""
