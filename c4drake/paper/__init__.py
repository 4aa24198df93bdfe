"""The paper reproduced: its tension study (section 2.2) and every claim of sections 2.2 and 3.2."""
