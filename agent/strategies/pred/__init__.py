"""Pred: the paper's prediction-based planner (Alg. 2 and Alg. 3), on the group base that
Search shares (agent.strategies.group_strategy).

Modules by concept: `strategy` (the group's plan: Alg. 2 then Alg. 3), `prediction` (the
other groups' information and plans, Alg. 2 l. 2-7), `interception` (Alg. 3, spares and the
cycle fix), `handshake` (staying with an agent met until the news is exchanged), `tending`
(how Pred keeps whole-team plans, the deployment plan first).
"""

from agent.strategies.pred.strategy import PredStrategy

__all__ = ["PredStrategy"]
