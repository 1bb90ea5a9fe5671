"""The model: the robot, its camera and the target, the controller and the quantizer, simulated.

Nothing here knows of studies or statistics: :mod:`.interaction` (the image-space
model), :mod:`.controller` ((2)/(10)), :mod:`.quantization` (law (17)), :mod:`.plant`
(the 3-D truth), :mod:`.simulation` (the closed loop, batched and compiled),
:mod:`.reference` (the same loop in python-control), :mod:`.parameters` and
:mod:`.quantities` (Table I and the registry of what a study may perturb).
"""
