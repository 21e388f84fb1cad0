"""Human-to-Inspire retargeting, tactile-constrained refinement, processed-demonstration cache."""
