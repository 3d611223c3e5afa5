"""What a run writes for people: comparison tables and the run manifest (:mod:`.tables`), the README's results
block, figures (:mod:`.plots`, matplotlib loaded only here), the run folder of designs judged
(:mod:`.runs`) and the one self-contained page of it all, ``report/index.html`` (:mod:`.html`).

The top layer below the command line: it formats what validation measured and parses nothing back.
"""
