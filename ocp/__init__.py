"""Transcription of periodic SLIP-COP gaits as multi-phase NLPs and their solution with IPOPT."""
