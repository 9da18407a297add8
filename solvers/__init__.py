"""All-solutions direct geometrico-static problem (DGP) of under-constrained cable robots.

The modules, each importing only the engine and the ones listed before it:
``formulation`` (the R1 point equations and their search box), ``stability``
(certified stability), ``result`` (``Equilibrium``, ``SubsetReport``,
``DGPResult``), ``settings`` (the search strategy, ``DgpSettings``),
``equilibrium`` (the R1 contractor), ``formulation_r3`` (Berti's tension-free
R3), ``dgp`` (``solve_dgp`` over the taut sets) and ``job`` (``DgpJob``).
"""
