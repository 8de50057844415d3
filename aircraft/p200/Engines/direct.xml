<?xml version="1.0"?>
<!-- Direct thruster: the thrust is whatever the engine computes (see README.md, "Propulsion"). -->
<direct name="direct">
</direct>
