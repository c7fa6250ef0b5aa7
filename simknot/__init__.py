"""SimKnoT from Python, without the workers: ``simknot.local`` starts its processes."""
