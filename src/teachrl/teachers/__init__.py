"""Teachers: every source of human input (simulated, keyboard, speech, web) behind one protocol."""
