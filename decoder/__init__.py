"""famc.decoder — parses with famc.bitstream, runs its reconstruction process and writes outputs."""
