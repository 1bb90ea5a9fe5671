"""Output: figures (:mod:`.plots`, :mod:`.figures`), the report (:mod:`.report`), the words
(:mod:`.text`) and exports a robot or python-control can take (:mod:`.interop`).
"""
