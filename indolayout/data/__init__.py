"""The IndoScene-style layout dataset: splits, generation, files, loaders."""
