"""The analysis: C_M, C_N and the excess over a study's box, found and proved.

Lower bounds come from sampling and search (:mod:`.deficit`, :mod:`.search`,
:mod:`.statistics`, :mod:`.worst_case`); sound upper bounds from outward-rounded
interval enclosures and branch and bound (:mod:`.intervals`, :mod:`.bounds`);
the camera latency as a delay box (:mod:`.latency`); :func:`.constants.analyse`
puts them together with the verdict.
"""
