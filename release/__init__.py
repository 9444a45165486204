"""Dataset releases: BagIt bags that are also Hugging Face dataset folders, with Croissant."""
