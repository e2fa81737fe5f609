# The questionnaire (/survey) and why an answer is refused (the page and the
# JSON API). Every message here is shipped in every language.

survey-heading = About your experience
survey-lead-source = Sophie's log is complete. Please rate each statement from 1 (strongly disagree) to 7 (strongly agree). Every statement needs an answer.
survey-lead = { $pages ->
    [one] Sophie's log is complete. Please answer every question; only those marked "optional" may be left empty.
   *[other] Sophie's log is complete. Please answer every question on the { $pages } pages below, then send them all at the end; only those marked "optional" may be left empty.
}
survey-page = Page { $page } of { $pages }
survey-page-titled = Page { $page } of { $pages }: { $title }
survey-optional = (optional)
survey-range = ({ $min } to { $max })
survey-send = Send my answers
survey-hint-scale = Please choose an answer for this statement.
survey-hint-multiple = Please choose at least one.
survey-hint-choice = Please choose one answer.
survey-hint-number = Please give a number from { $min } to { $max }.
survey-hint-whole-number = Please give a whole number from { $min } to { $max }.
survey-hint-text = Please check this answer: at most { $max } characters.
survey-hint-required-text = Please check this answer: at most { $max } characters, and not empty.
survey-comment-too-long = the comment is longer than { $max } characters
survey-please-answer = please answer { $items }
survey-no-such-item = the questionnaire has no item { $items }
survey-not-the-source = this study has a questionnaire of its own: send its answers by item id, as `items`
survey-malformed = item `{ $item }`: give a number, a text, or a list of options
survey-why-missing = please answer it
survey-why-one-only = give one answer only
survey-why-scale = choose a whole number from 1 to { $points }
survey-why-choice = choose one of the options
survey-why-not-an-option = `{ $value }` is not one of the options
survey-why-too-long = at most { $max } characters
survey-why-number = give a number from { $min } to { $max }
survey-why-whole-number = give a whole number from { $min } to { $max }
