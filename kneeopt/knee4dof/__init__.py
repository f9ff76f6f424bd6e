"""The 4-DoF knee of seed 001: RRPP+4-SPS model, closest reachable pose, ligament lengths, adjustment."""
