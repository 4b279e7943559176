"""Temporary re-export of the controller API (replaced at merge by the real bottom module)."""

from controllers.base import FAULT_KINDS, ReferenceWindow, notify_fault

__all__ = ["FAULT_KINDS", "ReferenceWindow", "notify_fault"]
