"""The outputs layer: video (:mod:`.render`), figures (:mod:`.plots`) and text reports
(:mod:`.report`). They read logs and metrics; they never run physics of their own."""
