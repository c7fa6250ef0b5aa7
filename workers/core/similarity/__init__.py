"""Inter-task similarity: dynamics-based (Eq. 5.12) for continuous tasks."""

from workers.core.similarity.dynamics import SimilarityResult, dynamics_similarity

__all__ = ["SimilarityResult", "dynamics_similarity"]
