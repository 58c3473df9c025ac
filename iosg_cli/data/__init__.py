"""The one-shot matching dataset: object catalogue, splits by object, generation, loading."""
