"""CABAC: the H.264/AVC binary arithmetic coding engine (M-coder), contexts and binarisations."""
