// Page-level notices above the layout: what a link loaded, why a link or an autosave could
// not be used, a new version that is ready. One notice per id (a newer one replaces it);
// each can be dismissed. All text goes in as text nodes (dom.js), never as markup, because
// several notices quote untrusted input (a link, a stored value).
import { h, replaceChildren } from "./dom.js";

export class Notices {
  #root;

  /** @param {HTMLElement} root an empty container (index.html's #notices) */
  constructor(root) {
    this.#root = root;
  }

  /**
   * Shows (or replaces) notice `id`. `kind`: "info" | "error". `actions`: extra buttons,
   * `[{label, id?, onClick}]`.
   */
  show(id, text, { kind = "info", actions = [] } = {}) {
    const domId = `notice-${id}`;
    const el = document.getElementById(domId) ?? h("div", { id: domId });
    el.className = `notice ${kind}`;
    // An error interrupts (alert); information waits for a pause (status).
    el.setAttribute("role", kind === "error" ? "alert" : "status");
    replaceChildren(
      el,
      h("p", { class: "notice-text" }, text),
      h(
        "div",
        { class: "notice-actions" },
        actions.map((a) => h("button", { type: "button", id: a.id ?? null, class: "small", onclick: a.onClick }, a.label)),
        h("button", { type: "button", class: "small", "aria-label": "Dismiss this notice", onclick: () => el.remove() }, "Dismiss"),
      ),
    );
    if (!el.isConnected) this.#root.append(el);
    return el;
  }

  clear(id) {
    document.getElementById(`notice-${id}`)?.remove();
  }
}
