"""Optimisers over any `sim.problem.Problem`: pymoo GA first, CasADi refinement second."""
