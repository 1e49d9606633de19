// The share link: the page's address with the pose in the fragment (`#p1=…`, made by the wasm:
// exact f64 offsets, see docs/share-link.md), and the "Copy link" button's copy. Opening such a
// link applies the pose on start (crates/fatpad-web/src/web/runner.rs, `open_share_link`).

/** This page's address (query kept, e.g. `?model=`) with `fragment` as its fragment. */
export function shareLink(fragment) {
  const url = new URL(location.href);
  url.hash = fragment;
  return url.href;
}

/**
 * Copies `link` to the clipboard and says so in the status line for a moment. Where the
 * clipboard is refused (no permission, an insecure origin), the link is shown in a text field,
 * selected, to copy by hand.
 */
export async function copyShareLink(link) {
  const field = document.getElementById("share-url");
  const status = document.getElementById("progress-line");
  const say = (text) => {
    status.textContent = text;
    status.hidden = false;
    setTimeout(() => {
      if (status.textContent === text) status.hidden = true;
    }, 2500);
  };
  try {
    await navigator.clipboard.writeText(link);
    field.hidden = true;
    say("Link to this pose copied");
  } catch {
    field.value = link;
    field.hidden = false;
    field.focus();
    field.select();
    say("Copy the link from the field above");
  }
  return link;
}
