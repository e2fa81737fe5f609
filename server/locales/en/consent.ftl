# The default consent form, for a study file without `[[consent]]`: one
# message per section (its heading), its paragraphs as `.p1`, `.p2`, ...
# The sections are listed, in order, in `server/src/locale/consent.rs`.

consent-voluntary = Taking part and stopping
    .p1 = Taking part is voluntary. You may stop at any moment, for any reason, simply by closing the page.
    .p2 = After you agree, every page has a link "Withdraw": it deletes everything this study stored about your session, at once and for good.
consent-why = Why we do this study
    .p1 = We study how people teach a computer character that learns from them, and which ways of teaching help it learn faster.
consent-what = What you will do
    .p1 = You read short instructions, then teach Sophie, a small robot in a virtual kitchen, to bake a cake by giving her feedback. When you think she has learned, she tries on her own. Then you answer { $items } short statements about the experience. It takes about 15 to 25 minutes.
    .p2 = We record what happens in the game (Sophie's actions, your feedback and when they happened) and your answers. We do not record your IP address, your browser or your name.
consent-risks = Risks and discomforts
    .p1 = There are no risks beyond those of ordinary computer use. If you feel tired or bored, take a break or stop.
consent-benefits = Benefits
    .p1 = There is no direct benefit to you. You help us understand how people teach machines.
consent-compensation = Compensation
    .p1 = After the questionnaire you may enter a raffle by giving an email address. The address is stored on its own, with no link to your session or answers, is used only to contact the winners, and is deleted after the draw.
consent-confidentiality = Confidentiality
    .p1 = Your data is stored under a random code, never with your name or email address. Results are published only as summaries over many participants. The anonymous game and questionnaire data may be shared with other researchers.
consent-contact-section = Contact
    .p1 = If you have a question about this study, please write to the contact named below.
consent-rights = Your rights
    .p1 = You may decline, stop at any time, withdraw your data while the study runs, and ask questions. By choosing "I agree" you confirm that you are at least 18 years old, that you have read this page, and that you want to take part.
