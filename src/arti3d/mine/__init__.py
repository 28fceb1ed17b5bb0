"""Data mining: from a pile of videos to clips worth annotating (paper §3 and its supplement)."""
