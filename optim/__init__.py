"""Optimisers over any `sim.core.problem.Problem`: pymoo GA first, CasADi refinement second."""
