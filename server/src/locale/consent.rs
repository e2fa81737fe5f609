//! The default consent form in the page's language, for a study file
//! without `[[consent]]` (its texts are `server/locales/<language>/consent.ftl`).

use super::catalogue::{Arg, Bundle};

/// The default form's sections, in order: each a message (the heading)
/// with its paragraphs as attributes.
const SECTIONS: &[&str] = &[
    "consent-voluntary",
    "consent-why",
    "consent-what",
    "consent-risks",
    "consent-benefits",
    "consent-compensation",
    "consent-confidentiality",
    "consent-contact-section",
    "consent-rights",
];

/// The section after which the consent page names the study's contact.
const CONTACT_SECTION: &str = "consent-contact-section";

/// One section of a consent form, ready for the page.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ConsentText {
    pub heading: String,
    pub paragraphs: Vec<String>,
    /// Whether the study's contact follows this section.
    pub names_contact: bool,
}

/// The default consent form from a language's bundle; `items` is the number
/// of questionnaire items.
pub(super) fn default_consent(bundle: &Bundle, items: usize) -> Vec<ConsentText> {
    let args: [Arg<'_>; 1] = [("items", items.into())];
    SECTIONS
        .iter()
        .map(|&id| {
            let (heading, paragraphs) = bundle
                .format_with_attributes(id, &args)
                .unwrap_or_else(|| (id.to_owned(), Vec::new()));
            ConsentText {
                heading,
                paragraphs,
                names_contact: id == CONTACT_SECTION,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::locale::catalogue::{Catalogue, SHIPPED};

    #[test]
    fn the_default_form_has_every_section_in_every_language() {
        for &language in SHIPPED {
            let form = default_consent(&Catalogue::shipped().bundle(language), 18);
            assert_eq!(form.len(), SECTIONS.len());
            for (section, id) in form.iter().zip(SECTIONS) {
                assert_ne!(section.heading, *id, "{language}: {id} is missing");
                assert!(
                    !section.paragraphs.is_empty(),
                    "{language}: {id} has no paragraph"
                );
            }
            assert_eq!(form.iter().filter(|s| s.names_contact).count(), 1);
            assert!(
                form[2].paragraphs[0].contains("18"),
                "{language}: the number of items"
            );
        }
    }
}
