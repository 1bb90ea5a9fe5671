"""The study: a validated TOML file (:mod:`.schema`) and the space it spans (:mod:`.space`).

A study names the nominal model, the gains, the uncertainty box, the region of
states, the target, the quantizer, the robot and the settings of every stage.
"""
