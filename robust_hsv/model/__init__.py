"""The plant: the paper's tables read from ``plants/`` (:mod:`.data`), the state layout, sensors at body
stations, the open-loop modes and their labels, the 21-state models of the family (:mod:`.plant`), and the
Dryden gust input (:mod:`.gust`).

May import the base modules only (errors, scaling, the file helpers); everything above reads the plant from here.
"""
