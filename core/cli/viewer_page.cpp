// The viewer page (cli/viewer/viewer.html with three.js inlined by cli/viewer/bundle.cmake), linked in whole; none
// in a build configured with TWOSQ_WITH_VIEWER=OFF.
#include <string_view>

#include "commands.hpp"

#ifdef TWOSQ_VIEWER_PAGE
asm(".pushsection .rodata\n"
    ".balign 16\n"
    ".globl twosq_viewer_page_begin\n"
    ".hidden twosq_viewer_page_begin\n"
    "twosq_viewer_page_begin:\n"
    ".incbin \"" TWOSQ_VIEWER_PAGE
    "\"\n"
    ".globl twosq_viewer_page_end\n"
    ".hidden twosq_viewer_page_end\n"
    "twosq_viewer_page_end:\n"
    ".popsection\n");

extern "C" const char twosq_viewer_page_begin[];
extern "C" const char twosq_viewer_page_end[];

std::string_view twosq::cli::viewer_page() {
  return {twosq_viewer_page_begin, std::size_t(twosq_viewer_page_end - twosq_viewer_page_begin)};
}
#else
std::string_view twosq::cli::viewer_page() { return {}; }
#endif
