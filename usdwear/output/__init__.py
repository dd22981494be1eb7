"""What ``process`` writes: the contract (:mod:`.contract`: names, keys, wiring), the overlay
authoring (:mod:`.author`) and the texture folder's locks and clean-up (:mod:`.folder`)."""
