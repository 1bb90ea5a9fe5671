"""Output: figures (:mod:`.plots`, :mod:`.figures`), the report's files
(:mod:`robustvt.output.report`), the words (:mod:`.text`, the report's in
:mod:`robustvt.output.text.run`) and exports a robot or python-control can take
(:mod:`.interop`).
"""
