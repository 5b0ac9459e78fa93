"""Headless flights as fast as the CPU allows: ``gustguard fly``'s contract (``fly``) and the
whole hover flown in one compiled loop (``hover_loop``)."""
